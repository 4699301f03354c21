"""Policies shared by the chapters: greedy and epsilon-greedy, as arrays and as action choices.

A policy is an array ``pi`` of shape ``(n_states, n_actions)`` whose rows sum to 1; a
deterministic policy has one-hot rows. States may have fewer actions than ``n_actions`` (the
gambler's problem): ``action_mask[s, a]`` says which exist, and no policy here gives
probability to an action that does not.

**The tie rules, stated once for the package.**

* *Epsilon-greedy* (every epsilon-greedy choice in :mod:`sutton.mc` and :mod:`sutton.td`,
  :func:`epsilon_greedy_action`, :class:`EpsilonGreedy`): with probability ``epsilon`` an
  action drawn uniformly from the state's available actions ``A(s)``; otherwise a greedy
  action, drawn uniformly from the actions that share the largest value (the book's "ties
  broken arbitrarily", made random so that no action is favoured by its index).
  :func:`epsilon_greedy_policy` is exactly the distribution of that choice: each available
  action gets ``epsilon / |A(s)|`` and each of the ``k`` tied greedy actions
  ``(1 - epsilon) / k`` on top.
* *Greedy, deterministic* (:func:`greedy_policy`, the ``policy`` of every result, and Monte
  Carlo ES's ``pi(s) <- argmax_a Q(s, a)``): a deterministic policy has to name one action, so
  ties go to the lowest action index, and the same Q always gives the same policy.
* *A deterministic target made epsilon-soft* (the behaviour of off-policy MC control,
  :meth:`EpsilonGreedy.soft`): with probability ``epsilon`` an available action uniformly at
  random, otherwise the target's own action, so its ties are the target's (the lowest index).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "greedy_policy",
    "epsilon_greedy_policy",
    "epsilon_greedy_action",
    "EpsilonGreedy",
    "policy_actions",
    "validate_policy",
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
    """The epsilon-greedy policy of Q as an array (§5.4, §6.5): the distribution of the epsilon-greedy choice.

    Each available action gets ``epsilon / |A(s)|``; the ``k`` actions tied for the largest
    ``Q[s, a]`` (among the available ones) share the remaining ``1 - epsilon``, ``(1 - epsilon) / k``
    each (the tie rule of the module docstring).

    Args:
        Q: action values, shape ``(n_states, n_actions)``.
        epsilon: the exploration rate in [0, 1].
        action_mask: which actions exist in each state (all when omitted).

    Example:
        >>> epsilon_greedy_policy(np.array([[0.0, 1.0], [2.0, 2.0]]), 0.1)
        array([[0.05, 0.95],
               [0.5 , 0.5 ]])
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    Q = np.asarray(Q, dtype=float)
    mask = np.ones(Q.shape, dtype=bool) if action_mask is None else np.asarray(action_mask, dtype=bool)
    explore = mask / mask.sum(axis=1, keepdims=True)
    Q = np.where(mask, Q, -np.inf)
    ties = mask & (Q == Q.max(axis=1, keepdims=True))
    return epsilon * explore + (1.0 - epsilon) * ties / ties.sum(axis=1, keepdims=True)


def epsilon_greedy_action(
    q: np.ndarray, epsilon: float, rng: np.random.Generator, action_mask: np.ndarray | None = None
) -> int:
    """Choose an action for one state: with probability epsilon uniformly at random, else greedily.

    The plain form of :class:`EpsilonGreedy` (same distribution, not the same random stream).
    Exploration draws from the available actions (``action_mask``, a boolean row; all when
    omitted); ties between greedy actions are broken uniformly at random (module docstring).

    Example:
        >>> rng = np.random.default_rng(0)
        >>> epsilon_greedy_action(np.array([0.0, 1.0]), 0.0, rng)
        1
        >>> sorted({epsilon_greedy_action(np.array([3.0, 3.0, 1.0]), 0.0, rng) for _ in range(100)})
        [0, 1]
    """
    q = np.asarray(q, dtype=float)
    available = np.arange(len(q)) if action_mask is None else np.flatnonzero(action_mask)
    # With probability epsilon: an available action uniformly at random
    if rng.random() < epsilon:
        return int(available[rng.integers(len(available))])
    # Otherwise: one of the greedy actions, uniformly at random
    values = q[available]
    ties = available[values == values.max()]
    return int(ties[0]) if len(ties) == 1 else int(ties[rng.integers(len(ties))])


class EpsilonGreedy:
    """Epsilon-greedy action choice for the inner loop of tabular control (§5.4, §6.4-6.6).

    ``choose(q, epsilon)`` returns, with probability ``epsilon``, an action drawn uniformly
    from ``0 .. n_actions - 1`` (or from ``available``, the state's list of actions, when
    given), and otherwise a greedy action of ``q`` (one row of Q), drawn uniformly from the
    actions tied for the largest value: the package's tie rule (module docstring), so the
    choice is distributed as :func:`epsilon_greedy_policy` says, as
    :func:`epsilon_greedy_action`'s is. It is about ten times faster than that function: the
    random numbers are drawn from ``rng`` in blocks and used as Python floats, and the greedy
    action is found with ``max`` and ``list.index`` on a Python list, so a step of an episode
    calls no numpy function. The choices are a pure function of ``rng``'s stream.

    With ``available``, the entries of ``q`` for the actions a state lacks must not win the
    max (the TD loops keep them at ``-inf``).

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
        >>> sorted({choose([0.0, 0.0, -np.inf], 1.0, [0, 1]) for _ in range(100)})  # action 2 is missing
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

    def choose(self, q: list[float], epsilon: float, available: list[int] | None = None) -> int:
        """An epsilon-greedy action for the action values ``q`` (a list; other sequences are converted).

        ``available``: the actions of this state (all ``n_actions`` when omitted).
        """
        if not self._uniforms:
            self._uniforms = self.rng.random(self.block).tolist()
        # With probability epsilon: explore, an available action uniformly at random
        if self._uniforms.pop() < epsilon:
            return self._explore(available)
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

    def soft(self, action: int, epsilon: float, available: list[int] | None = None) -> int:
        """``action`` made epsilon-soft: with probability ``epsilon`` an available action uniformly at random.

        The same random numbers, in the same order, as :meth:`choose` on values whose only
        greedy action is ``action``: the behaviour policy that follows a given (target) action
        and explores with ``epsilon``.
        """
        if not self._uniforms:
            self._uniforms = self.rng.random(self.block).tolist()
        if self._uniforms.pop() < epsilon:
            return self._explore(available)
        return action

    def _explore(self, available: list[int] | None) -> int:
        """An available action (of ``0 .. n_actions - 1`` when ``available`` is None) uniformly at random."""
        if available is not None:
            if not self._ties:
                self._ties = self.rng.random(self.block).tolist()
            return available[int(self._ties.pop() * len(available))]
        if not self._actions:
            self._actions = self.rng.integers(self.n_actions, size=self.block).tolist()
        return self._actions.pop()


def validate_policy(
    pi: np.ndarray, n_states: int, n_actions: int, action_mask: np.ndarray | None = None, name: str = "pi"
) -> np.ndarray:
    """Check that ``pi`` is a policy and return it as a (n_states, n_actions) float array.

    Two forms are accepted:

    * a matrix of shape ``(n_states, n_actions)`` whose rows are distributions over the
      available actions;
    * one action per state, an integer vector of shape ``(n_states,)``: the deterministic
      policy with those one-hot rows (what ``result.actions`` and ``np.argmax(pi, axis=1)`` give).

    Raises ``ValueError`` saying what is wrong otherwise: a wrong shape, negative, NaN or
    non-normalised rows, a non-integer action vector, an action outside ``[0, n_actions)``, or
    an action (or probability) on an action that a state does not have under ``action_mask``.

    Example:
        >>> validate_policy([[0.5, 0.5]], 1, 2)
        array([[0.5, 0.5]])
        >>> validate_policy([1, 0], 2, 2)
        array([[0., 1.],
               [1., 0.]])
    """
    raw = np.asarray(pi)
    if raw.ndim == 1 and raw.shape == (n_states,):
        # One action per state: an integer vector becomes one-hot rows.
        if not (np.issubdtype(raw.dtype, np.integer) and raw.dtype != np.bool_):
            raise ValueError(
                f"{name} has shape ({n_states},): one action per state, which must be integers, got {raw.dtype} "
                f"values (pass a (n_states, n_actions) = ({n_states}, {n_actions}) matrix for a stochastic policy)"
            )
        outside = np.flatnonzero((raw < 0) | (raw >= n_actions))
        if outside.size:
            s = outside[0]
            raise ValueError(f"{name}[{s}] is action {raw[s]}, outside [0, {n_actions})")
        if action_mask is not None:
            missing = np.flatnonzero(~np.asarray(action_mask, dtype=bool)[np.arange(n_states), raw])
            if missing.size:
                s = missing[0]
                raise ValueError(f"{name}[{s}] is action {raw[s]}, which state {s} does not have")
        one_hot = np.zeros((n_states, n_actions))
        one_hot[np.arange(n_states), raw] = 1.0
        return one_hot
    pi = np.asarray(raw, dtype=float)
    if pi.shape != (n_states, n_actions):
        raise ValueError(
            f"{name} must have shape (n_states, n_actions) = ({n_states}, {n_actions}), or ({n_states},) for one "
            f"action per state; got {pi.shape}"
        )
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
