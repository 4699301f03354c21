"""Helpers shared by the benchmarks (not part of the package)."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np


def raw_step_rate(make, n_steps: int, seed: int = 0) -> float:
    """Steps per CPU second of a bare loop with pre-drawn random actions over what the algorithms step.

    Below gymnasium's bookkeeping wrappers (as the algorithms step), honouring the TimeLimit.
    """
    env = make()
    layer, limit, fast = env, None, True
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, gym.wrappers.TimeLimit):
            limit = layer._max_episode_steps
        elif not isinstance(layer, (gym.wrappers.OrderEnforcing, gym.wrappers.PassiveEnvChecker)):
            fast = False
        layer = layer.env
    target = layer if fast else env
    limit = limit if fast else None
    actions = np.random.default_rng(seed).integers(env.action_space.n, size=n_steps).tolist()
    env.reset(seed=seed)
    reset, step = target.reset, target.step
    start = time.process_time()
    reset()
    t = 0
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        t += 1
        if terminated or truncated or t == limit:
            reset()
            t = 0
    return n_steps / (time.process_time() - start)
