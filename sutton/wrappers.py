"""gymnasium wrappers used by the chapters and the seed experiments.

Each wrapper is a small, documented gymnasium ``Wrapper`` subclass; algorithms run on the
wrapped env like on any other.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__: list[str] = []
