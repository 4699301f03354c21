"""Named finite MDPs of the book and of gymnasium, as :class:`~sutton.mdp.TabularMDP` objects.

Each function returns the exact model, so that any learning method can be checked against the
DP solution of the same problem.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from sutton.mdp import TabularMDP

__all__ = ["frozen_lake", "taxi", "cliff_walking", "gridworld", "gamblers_problem", "random_mdp"]

#: Action names of the book's grid worlds and of gymnasium's FrozenLake/CliffWalking.
FROZEN_LAKE_ACTIONS = ("left", "down", "right", "up")
GRIDWORLD_ACTIONS = ("up", "right", "down", "left")


def frozen_lake(map_name: str = "4x4", desc: list[str] | None = None, is_slippery: bool = True) -> TabularMDP:
    """gymnasium's ``FrozenLake-v1`` as an exact model; states are labelled ``(row, col)``.

    Args:
        map_name: ``"4x4"`` or ``"8x8"`` (ignored when ``desc`` is given).
        desc: a custom map, rows of ``S``, ``F``, ``H``, ``G`` as gymnasium accepts.
        is_slippery: the intended move happens with probability 1/3, each perpendicular
            move with 1/3 (gymnasium's rule).

    Example:
        >>> mdp = frozen_lake("8x8")
        >>> mdp.n_states, mdp.n_actions
        (64, 4)
    """
    env = gym.make("FrozenLake-v1", map_name=map_name, desc=desc, is_slippery=is_slippery)
    n_cols = env.unwrapped.ncol
    mdp = TabularMDP.from_gymnasium(env, name=f"FrozenLake {env.unwrapped.nrow}x{n_cols}")
    mdp.labels = [divmod(s, n_cols) for s in range(mdp.n_states)]
    mdp.desc = env.unwrapped.desc.astype(str)
    return mdp


def taxi() -> TabularMDP:
    """gymnasium's ``Taxi-v4`` (same default dynamics as the removed Taxi-v3) as an exact model.

    States are labelled ``(taxi_row, taxi_col, passenger_location, destination)``; the start
    distribution is gymnasium's (300 equally likely states: passenger not in the taxi and not
    at its destination).

    Example:
        >>> mdp = taxi()
        >>> mdp.n_states, mdp.n_actions, int((mdp.initial > 0).sum())
        (500, 6, 300)
    """
    env = gym.make("Taxi-v4")
    mdp = TabularMDP.from_gymnasium(env, name="Taxi-v4")
    mdp.labels = [tuple(int(x) for x in env.unwrapped.decode(s)) for s in range(mdp.n_states)]
    return mdp


def cliff_walking() -> TabularMDP:
    """gymnasium's ``CliffWalking-v1`` (book Example 6.6) as an exact model, labelled ``(row, col)``.

    A 4x12 grid, start at the bottom left, goal at the bottom right; -1 per step, and a step
    into the cliff costs -100 and sends the agent back to the start (the episode goes on).

    Example:
        >>> mdp = cliff_walking()
        >>> mdp.n_states, bool(mdp.terminal[47])
        (48, True)
    """
    mdp = TabularMDP.from_gymnasium(gym.make("CliffWalking-v1"), name="CliffWalking-v1")
    mdp.labels = [divmod(s, 12) for s in range(mdp.n_states)]
    return mdp


def gridworld(size: int = 4) -> TabularMDP:
    """The 4x4 grid world of Example 4.1.

    States 0..15 numbered row by row; the top-left and bottom-right corners are terminal.
    Actions ``up, right, down, left`` (0..3) move deterministically; a move off the grid leaves
    the state unchanged. Every transition earns -1. Episodes start uniformly in the 14
    non-terminal cells.

    Example:
        >>> mdp = gridworld()
        >>> mdp.n_states, mdp.R[1, 3], bool(mdp.terminal[0])
        (16, np.float64(-1.0), True)
    """
    moves = ((-1, 0), (0, 1), (1, 0), (0, -1))
    terminal = {0, size * size - 1}
    transitions = []
    for s in range(size * size):
        row, col = divmod(s, size)
        if s in terminal:
            transitions.append([[(1.0, s, 0.0, True)] for _ in moves])
            continue
        actions = []
        for d_row, d_col in moves:
            r2, c2 = row + d_row, col + d_col
            s_next = r2 * size + c2 if 0 <= r2 < size and 0 <= c2 < size else s
            actions.append([(1.0, s_next, -1.0, s_next in terminal)])
        transitions.append(actions)
    labels = [divmod(s, size) for s in range(size * size)]
    return TabularMDP(transitions, labels=labels, name=f"Gridworld {size}x{size} (Example 4.1)")


def gamblers_problem(p_heads: float = 0.4, goal: int = 100) -> TabularMDP:
    """The gambler's problem of Example 4.3.

    The state is the gambler's capital ``s`` in ``0..goal``; ``0`` and ``goal`` are terminal.
    In state ``s`` the stake is ``1 .. min(s, goal - s)``, and **action ``a`` is a stake of
    ``a + 1``**. The coin comes up heads with probability ``p_heads`` and the gambler wins the
    stake; otherwise loses it. The reward is +1 on reaching the goal, 0 otherwise
    (undiscounted: use ``gamma=1``).

    Departure from the book: the book also allows a stake of 0. It never ends the episode, so
    under gamma = 1 a policy that uses it cannot be evaluated, and it is never strictly better
    than a real bet; we leave it out.

    Example:
        >>> mdp = gamblers_problem()
        >>> mdp.n_states, mdp.n_actions, int(mdp.action_mask[25].sum())
        (101, 50, 25)
    """
    if not 0.0 < p_heads < 1.0:
        raise ValueError(f"p_heads must be in (0, 1), got {p_heads}")
    if goal < 2:
        raise ValueError(f"goal must be at least 2, got {goal}")
    transitions = [[[(1.0, 0, 0.0, True)]]]
    for s in range(1, goal):
        actions = []
        for stake in range(1, min(s, goal - s) + 1):
            win, lose = s + stake, s - stake
            actions.append(
                [(p_heads, win, float(win == goal), win == goal), (1.0 - p_heads, lose, 0.0, lose == 0)]
            )
        transitions.append(actions)
    transitions.append([[(1.0, goal, 0.0, True)]])
    return TabularMDP(transitions, name=f"Gambler's problem (p_h={p_heads})")


def random_mdp(
    n_states: int,
    n_actions: int,
    seed: int | np.random.Generator | None = None,
    *,
    episodic: bool = True,
    n_outcomes: int | None = None,
    terminate_probability: tuple[float, float] = (0.1, 0.5),
    reward_range: tuple[float, float] = (-1.0, 1.0),
) -> TabularMDP:
    """A random finite MDP, used by the property-based tests.

    For each (s, a) the next states are ``n_outcomes`` distinct states (all states when
    omitted) with Dirichlet(1) probabilities and a uniform reward each. In the *episodic*
    variant every (s, a) also ends the episode with a probability drawn uniformly from
    ``terminate_probability``, so every policy terminates with probability 1 and gamma = 1 is
    allowed; the *continuing* variant never terminates (use gamma < 1). Episodes start
    uniformly in any state.

    Example:
        >>> mdp = random_mdp(5, 3, seed=0)
        >>> mdp.n_states, mdp.n_actions
        (5, 3)
    """
    if n_states < 1 or n_actions < 1:
        raise ValueError(f"need n_states >= 1 and n_actions >= 1, got {n_states}, {n_actions}")
    rng = np.random.default_rng(seed)
    k = n_states if n_outcomes is None else min(n_outcomes, n_states)
    low, high = terminate_probability
    transitions = []
    for s in range(n_states):
        actions = []
        for a in range(n_actions):
            successors = rng.choice(n_states, size=k, replace=False)
            probs = rng.dirichlet(np.ones(k))
            rewards = rng.uniform(*reward_range, size=k)
            p_end = rng.uniform(low, high) if episodic else 0.0
            outcomes = [((1 - p_end) * p, int(s2), float(r), False) for p, s2, r in zip(probs, successors, rewards)]
            if episodic:
                outcomes.append((p_end, s, float(rng.uniform(*reward_range)), True))
            actions.append(outcomes)
        transitions.append(actions)
    kind = "episodic" if episodic else "continuing"
    return TabularMDP(transitions, initial=np.full(n_states, 1.0 / n_states), name=f"random {kind} MDP")
