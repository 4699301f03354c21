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


@st.composite
def acyclic_mdps(draw, max_states: int = 6, max_actions: int = 3):
    """A random episodic MDP whose transitions only go to higher-numbered states, so no state repeats in an episode.

    Each (s, a) ends the episode with a random probability (always, from the last state) and
    otherwise moves to a state above s; rewards are uniform in [-1, 1]; starts are uniform.
    """
    import numpy as np

    from sutton.mdp import TabularMDP

    n_states = draw(st.integers(1, max_states))
    n_actions = draw(st.integers(1, max_actions))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    transitions = []
    for s in range(n_states):
        actions = []
        for _ in range(n_actions):
            later = np.arange(s + 1, n_states)
            p_end = 1.0 if later.size == 0 else rng.uniform(0.1, 0.9)
            probs = rng.dirichlet(np.ones(later.size)) * (1 - p_end) if later.size else []
            outcomes = [(float(p), int(s2), float(rng.uniform(-1, 1)), False) for p, s2 in zip(probs, later)]
            outcomes.append((p_end, s, float(rng.uniform(-1, 1)), True))
            actions.append(outcomes)
        transitions.append(actions)
    return TabularMDP(transitions, initial=np.full(n_states, 1.0 / n_states), name="random acyclic MDP")
