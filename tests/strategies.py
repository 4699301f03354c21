"""Hypothesis strategies shared by every chapter's tests: small random MDPs."""

from __future__ import annotations

from hypothesis import strategies as st

from sutton.models import random_mdp


@st.composite
def mdps(draw, episodic: bool = True, max_states: int = 6, max_actions: int = 3, sparse: bool | None = None):
    """A random finite MDP from :func:`sutton.models.random_mdp`.

    The strategy draws the sizes, the sparsity (how many successors each (s, a) has) and the
    model's seed; hypothesis shrinks towards few states and actions.
    """
    n_states = draw(st.integers(1, max_states))
    n_actions = draw(st.integers(1, max_actions))
    n_outcomes = draw(st.integers(1, n_states)) if sparse in (None, True) else None
    seed = draw(st.integers(0, 2**32 - 1))
    return random_mdp(n_states, n_actions, seed, episodic=episodic, n_outcomes=n_outcomes)


gammas = st.sampled_from([0.0, 0.5, 0.9, 0.99])
