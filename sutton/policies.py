"""Policies shared by the chapters: greedy and epsilon-greedy, as arrays and as action choices.

A policy is an array ``pi`` of shape ``(n_states, n_actions)`` whose rows sum to 1; a
deterministic policy has one-hot rows.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = [
    "greedy_policy",
    "epsilon_greedy_policy",
    "epsilon_greedy_action",
    "EpsilonGreedy",
    "policy_actions",
    "validate_policy",
    "Schedule",
    "as_schedule",
    "linear_schedule",
    "exponential_schedule",
    "PerVisit",
]


def greedy_policy(Q: np.ndarray, action_mask: np.ndarray | None = None, atol: float = 0.0) -> np.ndarray:
    """One-hot greedy policy ``argmax_a Q[s, a]``; ties go to the lowest action index.

    Args:
        Q: action values, shape ``(n_states, n_actions)``.
        action_mask: which actions exist in each state (all when omitted).
        atol: actions within ``atol`` of the best count as tied (then the lowest index wins).

    Example:
        >>> greedy_policy(np.array([[1.0, 2.0], [3.0, 3.0]]))
        array([[0., 1.],
               [1., 0.]])
    """
    Q = np.asarray(Q, dtype=float)
    if action_mask is not None:
        Q = np.where(action_mask, Q, -np.inf)
    best = Q.max(axis=1, keepdims=True)
    A = np.argmax(Q >= best - atol, axis=1)
    pi = np.zeros(Q.shape)
    pi[np.arange(Q.shape[0]), A] = 1.0
    return pi


def epsilon_greedy_policy(Q: np.ndarray, epsilon: float, action_mask: np.ndarray | None = None) -> np.ndarray:
    """The epsilon-greedy policy of Q as an array (§5.4, §6.5).

    Each available action gets ``epsilon / |A(s)|``; the greedy action (lowest index among
    ties) gets the remaining ``1 - epsilon`` on top.

    Example:
        >>> epsilon_greedy_policy(np.array([[0.0, 1.0]]), 0.1)
        array([[0.05, 0.95]])
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    Q = np.asarray(Q, dtype=float)
    mask = np.ones(Q.shape, dtype=bool) if action_mask is None else np.asarray(action_mask, dtype=bool)
    explore = mask / mask.sum(axis=1, keepdims=True)
    return epsilon * explore + (1.0 - epsilon) * greedy_policy(Q, mask)


def epsilon_greedy_action(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """Choose an action for one state: with probability epsilon uniformly at random, else greedily.

    Ties in ``q`` go to the lowest index, so the choice is a pure function of ``rng``'s stream.

    Example:
        >>> epsilon_greedy_action(np.array([0.0, 1.0]), 0.0, np.random.default_rng(0))
        1
    """
    if rng.random() < epsilon:
        return int(rng.integers(len(q)))
    return int(np.argmax(q))


class EpsilonGreedy:
    """Epsilon-greedy action choice for the inner loop of tabular control (§5.4, §6.4-6.6).

    ``choose(q, epsilon)`` returns, with probability ``epsilon``, an action drawn uniformly
    from ``0 .. n_actions - 1``, and otherwise a greedy action of ``q`` (one row of Q); ties
    between greedy actions are broken uniformly at random (the book's "ties broken
    arbitrarily"). It does what :func:`epsilon_greedy_action` does, about ten times faster:
    the random numbers are drawn from ``rng`` in blocks and used as Python floats, and the
    greedy action is found with ``max`` and ``list.index`` on a Python list, so a step of an
    episode calls no numpy function. The choices are a pure function of ``rng``'s stream.

    Args:
        n_actions: the number of actions (the length of every ``q``).
        rng: the generator of the calling function (one ``default_rng(seed)`` per function).
        block: how many random numbers to draw at a time.

    Example:
        >>> choose = EpsilonGreedy(2, np.random.default_rng(0)).choose
        >>> choose([0.0, 1.0], 0.0), choose([5.0, 1.0], 0.0)
        (1, 0)
        >>> sorted({choose([0.0, 0.0], 0.0) for _ in range(100)})  # a tie: both actions occur
        [0, 1]
    """

    def __init__(self, n_actions: int, rng: np.random.Generator, block: int = 4096) -> None:
        if n_actions < 1:
            raise ValueError(f"n_actions must be at least 1, got {n_actions}")
        self.n_actions = int(n_actions)
        self.rng = rng
        self.block = int(block)
        self._uniforms: list[float] = []
        self._actions: list[int] = []
        self._ties: list[float] = []

    def choose(self, q: list[float], epsilon: float) -> int:
        """An epsilon-greedy action for the action values ``q`` (a list; other sequences are converted)."""
        if not self._uniforms:
            self._uniforms = self.rng.random(self.block).tolist()
        # With probability epsilon: explore, an action uniformly at random
        if self._uniforms.pop() < epsilon:
            if not self._actions:
                self._actions = self.rng.integers(self.n_actions, size=self.block).tolist()
            return self._actions.pop()
        # Otherwise exploit: a greedy action, ties broken uniformly at random
        if type(q) is not list:
            q = list(q)
        best = max(q)
        if q.count(best) == 1:
            return q.index(best)
        ties = [a for a, value in enumerate(q) if value == best]
        if not self._ties:
            self._ties = self.rng.random(self.block).tolist()
        return ties[int(self._ties.pop() * len(ties))]


def validate_policy(
    pi: np.ndarray, n_states: int, n_actions: int, action_mask: np.ndarray | None = None, name: str = "pi"
) -> np.ndarray:
    """Check that ``pi`` is a (n_states, n_actions) array of distributions (over available actions).

    Returns ``pi`` as a float array; raises ``ValueError`` saying what is wrong otherwise.

    Example:
        >>> validate_policy([[0.5, 0.5]], 1, 2)
        array([[0.5, 0.5]])
    """
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (n_states, n_actions):
        raise ValueError(f"{name} must have shape (n_states, n_actions) = ({n_states}, {n_actions}), got {pi.shape}")
    if np.any(~np.isfinite(pi)) or np.any(pi < 0):
        raise ValueError(f"{name} has negative, NaN or infinite probabilities")
    sums = pi.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-8)
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] sums to {sums[bad[0]]:.10g}; every row must sum to 1")
    if action_mask is not None and np.any(pi[~action_mask] > 0):
        s, a = np.argwhere((pi > 0) & ~action_mask)[0]
        raise ValueError(f"{name} gives probability to action {a}, which state {s} does not have")
    return pi


def policy_actions(pi: np.ndarray) -> np.ndarray:
    """The action of each state of a deterministic policy (argmax of each row)."""
    return np.argmax(np.asarray(pi), axis=1)


# ---------------------------------------------------------------------------- schedules
Schedule = Callable[[int], float]


def as_schedule(value: float | Schedule) -> Schedule:
    """A constant becomes a schedule that always returns it; a callable is returned unchanged."""
    if callable(value):
        return value
    constant = float(value)
    return lambda t: constant


def linear_schedule(start: float, end: float, duration: float) -> Schedule:
    """Anneal linearly from ``start`` to ``end`` over ``duration`` steps (or episodes), then stay at ``end``.

    The seed notebook's tabular epsilon: ``linear_schedule(1.0, 0.0, episodes / eps_mult)``.

    Example:
        >>> eps = linear_schedule(1.0, 0.1, 10)
        >>> eps(0), eps(5), eps(100)
        (1.0, 0.55, 0.1)
    """
    if duration <= 0:
        raise ValueError(f"duration must be > 0, got {duration}")
    return lambda t: end if t >= duration else start + (end - start) * t / duration


def exponential_schedule(start: float, end: float, decay: float) -> Schedule:
    """Multiply by ``decay`` every step, never below ``end``: ``max(end, start * decay**t)``.

    The seed notebook's DQN epsilon: ``exponential_schedule(1.0, 0.01, 0.999)``.

    Example:
        >>> eps = exponential_schedule(1.0, 0.01, 0.5)
        >>> eps(0), eps(1), eps(100)
        (1.0, 0.5, 0.01)
    """
    if not 0 < decay <= 1:
        raise ValueError(f"decay must be in (0, 1], got {decay}")
    return lambda t: max(end, start * decay**t)


class PerVisit:
    """A step-size schedule of the *visit count*: ``alpha = schedule(n)`` for the n-th update of a pair.

    Chapter 6's algorithms call an ``alpha`` schedule with the episode number. Wrapped in
    ``PerVisit``, it is called instead with ``n = 1, 2, ...``, the number of updates of the
    state-action pair (or state, for prediction) so far, including the current one, as the
    step sizes ``alpha_n(a)`` of §2.5 (eq. 2.7): ``PerVisit(lambda n: 1 / n)`` makes each
    estimate a sample average of its targets, and any schedule with ``sum alpha_n = inf``,
    ``sum alpha_n**2 < inf`` meets the stochastic-approximation conditions for every pair,
    however rarely it is visited.

    Example:
        >>> alpha = PerVisit(lambda n: 1 / n)
        >>> alpha(1), alpha(4)
        (1.0, 0.25)
    """

    def __init__(self, schedule: Schedule) -> None:
        if not callable(schedule):
            raise TypeError(f"PerVisit needs a callable schedule of the visit count, got {schedule!r}")
        self.schedule = schedule

    def __call__(self, n: int) -> float:
        return self.schedule(n)

    def __repr__(self) -> str:
        return f"PerVisit({self.schedule!r})"
