"""Chapter 4: dynamic programming on a known model (:class:`~sutton.mdp.TabularMDP`).

* :func:`policy_evaluation` -- §4.1, iterative policy evaluation, for estimating V ≈ v_pi
* :func:`q_from_v` -- eq. 4.6, the one-step look-ahead q(s, a) from V
* :func:`policy_improvement` -- §4.2, the greedy policy with respect to V
* :func:`policy_iteration` -- §4.3, policy iteration, for estimating pi ≈ pi*
* :func:`value_iteration` -- §4.4, value iteration, for estimating pi ≈ pi*

Every sweep comes in two forms. ``in_place=True`` is the book's box: states are updated one
after another, and later states in the same sweep already see the new values of earlier ones.
``in_place=False`` is the two-array version the text describes: every state is updated from
the previous sweep's values, which numpy does for all states at once.

Stopping rules and what they guarantee. A sweep (either form) is a gamma-contraction in the
max norm, so when the last sweep changed no value by more than ``delta`` the result is within
``gamma * delta / (1 - gamma)`` of the fixed point. Every result carries that number as
``error_bound`` (``inf`` when gamma = 1, where no such bound holds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sutton.mdp import TabularMDP
from sutton.policies import greedy_policy

__all__ = [
    "ConvergenceError",
    "PolicyEvaluationResult",
    "PolicyIterationResult",
    "ValueIterationResult",
    "policy_evaluation",
    "q_from_v",
    "policy_improvement",
    "policy_iteration",
    "value_iteration",
]

#: The functions a student writes in ``python -m sutton exercise dp``.
EXERCISES = ("policy_evaluation", "q_from_v", "policy_improvement", "policy_iteration", "value_iteration")


_DENSE_MAX_STATES = 256  # measured: a dense P @ V beats the sparse gather below about this size


class ConvergenceError(ValueError):
    """An iteration reached its sweep limit without meeting its stopping rule."""


@dataclass(frozen=True)
class PolicyEvaluationResult:
    """Result of :func:`policy_evaluation`.

    Attributes:
        V: the estimate of v_pi, shape ``(n_states,)``.
        policy: the evaluated policy pi.
        sweeps: number of sweeps done.
        deltas: the largest change of any state's value in each sweep.
        error_bound: ``max_s |V(s) - v_pi(s)|`` is at most this (``gamma * deltas[-1] / (1 - gamma)``).
        history: ``V`` before the first sweep and after each sweep, shape
            ``(sweeps + 1, n_states)``, when ``record_history=True``; else ``None``.
    """

    V: np.ndarray
    policy: np.ndarray
    sweeps: int
    deltas: np.ndarray
    error_bound: float
    history: np.ndarray | None = None


@dataclass(frozen=True)
class PolicyIterationResult:
    """Result of :func:`policy_iteration`.

    Attributes:
        V: the value of the final policy, shape ``(n_states,)``.
        policy: the final deterministic policy, one-hot rows.
        iterations: number of evaluation-improvement rounds.
        sweeps: evaluation sweeps done in all rounds together.
        deltas: every evaluation sweep's largest change, all rounds concatenated.
        error_bound: ``max_s |V(s) - v*(s)|`` is at most this.
        policies: the policy after each improvement step, shape ``(iterations, n_states)``
            (actions).
    """

    V: np.ndarray
    policy: np.ndarray
    iterations: int
    sweeps: int
    deltas: np.ndarray
    error_bound: float
    policies: np.ndarray


@dataclass(frozen=True)
class ValueIterationResult:
    """Result of :func:`value_iteration`.

    Attributes:
        V: the estimate of v*, shape ``(n_states,)``.
        policy: the deterministic policy greedy with respect to ``V``, one-hot rows.
        sweeps: number of sweeps done.
        deltas: the largest change of any state's value in each sweep.
        error_bound: ``max_s |V(s) - v*(s)|`` is at most this (``gamma * deltas[-1] / (1 - gamma)``).
        history: ``V`` before the first sweep and after each sweep, when ``record_history=True``.
    """

    V: np.ndarray
    policy: np.ndarray
    sweeps: int
    deltas: np.ndarray
    error_bound: float
    history: np.ndarray | None = None


# ---------------------------------------------------------------------------- §4.1
def policy_evaluation(
    mdp: TabularMDP,
    pi: np.ndarray,
    gamma: float,
    theta: float = 1e-8,
    in_place: bool = True,
    max_sweeps: int = 10_000,
    V: np.ndarray | None = None,
    record_history: bool = False,
) -> PolicyEvaluationResult:
    """§4.1, Iterative Policy Evaluation, for estimating V ≈ v_pi.

    Pseudocode (in our words):

    1. Start from any V, with V(terminal) = 0.
    2. Repeat sweeps over the states: for each s, remember v = V(s), replace V(s) by the
       expected one-step return under pi,
       ``sum_a pi(a|s) sum_{s', r} p(s', r | s, a) [r + gamma V(s')]``,
       and track delta, the largest |v - V(s)| of the sweep.
    3. Stop when delta < theta.

    With ``in_place=False`` each sweep reads only the previous sweep's values (two arrays),
    and is computed for all states at once.

    Args:
        mdp: the model.
        pi: the policy, shape ``(n_states, n_actions)``, rows summing to 1.
        gamma: discount rate in [0, 1].
        theta: stop when a sweep changes no value by ``theta`` or more; must be > 0.
        in_place: the box's in-place sweep (True) or the two-array sweep (False).
        max_sweeps: give up after this many sweeps with :class:`ConvergenceError`.
        V: initial values (zeros when omitted); terminal states are set to 0.
        record_history: keep V after every sweep in ``result.history``.

    Returns:
        PolicyEvaluationResult with ``V``, ``sweeps``, ``deltas``, ``error_bound``.

    Raises:
        ValueError: gamma outside [0, 1], theta <= 0, or a malformed policy.
        ConvergenceError: no convergence within ``max_sweeps`` (with gamma = 1 this means
            the policy does not terminate from some states).

    Example:
        >>> from sutton.models import gridworld
        >>> mdp = gridworld()
        >>> result = policy_evaluation(mdp, mdp.uniform_policy(), gamma=1.0)
        >>> np.round(result.V[:4], 1)
        array([  0., -14., -20., -22.])
    """
    _check_gamma_theta(gamma, theta)
    pi = mdp.validate_policy(pi)
    _check_sweeps(max_sweeps)
    # Initialize V(s) arbitrarily, and V(terminal) = 0
    V = _initial_values(mdp, V)
    r_pi, weights, next_states = _expected_model(mdp, pi)
    if in_place:
        successors = _successor_lists(gamma * weights, next_states)
    else:
        lookahead = _discounted_policy_lookahead(mdp, pi, gamma, weights, next_states)
    history = [V.copy()] if record_history else None
    deltas = []
    # Loop ... until delta < theta
    for _ in range(max_sweeps):
        if in_place:
            delta = _evaluation_sweep_in_place(V, r_pi, successors)
        else:
            delta = _evaluation_sweep_two_array(V, r_pi, lookahead)
        deltas.append(delta)
        if record_history:
            history.append(V.copy())
        if delta < theta:
            break
    else:
        _raise_not_converged("policy_evaluation", max_sweeps, delta, gamma)
    return PolicyEvaluationResult(
        V=V,
        policy=pi,
        sweeps=len(deltas),
        deltas=np.array(deltas),
        error_bound=_error_bound(gamma, deltas[-1]),
        history=None if history is None else np.array(history),
    )


def _evaluation_sweep_in_place(V, r_pi, successors) -> float:
    """One sweep of the box: each V(s) is replaced at once, so later states see it.

    ``successors[s]`` lists ``(gamma * P_pi(s'|s), s')``. Python floats in plain loops: for
    a sequential sweep that is several times faster than numpy calls per state.
    """
    values = V.tolist()
    delta = 0.0
    for s, (r, outcomes) in enumerate(zip(r_pi.tolist(), successors)):
        v = values[s]
        # V(s) <- sum_a pi(a|s) sum_{s',r} p(s',r|s,a) [r + gamma V(s')]
        new = r
        for gamma_p, s_next in outcomes:
            new += gamma_p * values[s_next]
        values[s] = new
        # delta <- max(delta, |v - V(s)|)
        change = new - v if new > v else v - new
        if change > delta:
            delta = change
    V[:] = values
    return delta


def _evaluation_sweep_two_array(V, r_pi, lookahead) -> float:
    """One sweep from the old values only: V_{k+1} = r_pi + gamma P_pi V_k for all states at once."""
    v = V.copy()
    np.add(r_pi, lookahead(v), out=V)
    return float(np.abs(V - v).max())


# ---------------------------------------------------------------------------- eq. 4.6
def q_from_v(mdp: TabularMDP, V: np.ndarray, gamma: float) -> np.ndarray:
    """Eq. 4.6: q(s, a) = sum_{s', r} p(s', r | s, a) [r + gamma V(s')] for all s, a at once.

    Actions a state does not have get ``-inf``.

    Example:
        >>> from sutton.models import gridworld
        >>> q_from_v(gridworld(), np.zeros(16), 1.0)[1]
        array([-1., -1., -1., -1.])
    """
    V = np.asarray(V, dtype=float)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V must have shape ({mdp.n_states},), got {V.shape}")
    Q = mdp.R + gamma * mdp.expected_next_value(V)
    return np.where(mdp.action_mask, Q, -np.inf)


# ---------------------------------------------------------------------------- §4.2
def policy_improvement(
    mdp: TabularMDP, V: np.ndarray, gamma: float, pi: np.ndarray | None = None, atol: float = 1e-9
) -> tuple[np.ndarray, bool]:
    """§4.2/§4.3, the policy-improvement step: act greedily with respect to V.

    Pseudocode (in our words): policy_stable = true; for each state s, remember
    old_action = pi(s), set pi(s) to an action maximising
    ``sum_{s', r} p(s', r | s, a) [r + gamma V(s')]``, and if old_action changed, the policy
    is not stable.

    Ties (Exercise 4.4). The box as printed can switch forever between equally good actions
    and never report a stable policy. Here an action is replaced only when another one is
    better by more than ``atol``; so the policy is stable exactly when no action improves on
    it, and policy iteration always terminates.

    Args:
        mdp: the model.
        V: state values, shape ``(n_states,)``.
        gamma: discount rate in [0, 1].
        pi: the current deterministic policy (one-hot rows); when omitted every state takes
            a greedy action, lowest index among ties.
        atol: how much better an action must be to replace the current one.

    Returns:
        ``(new_pi, policy_stable)``: the improved one-hot policy, and whether no state changed.

    Example:
        >>> from sutton.models import gridworld
        >>> mdp = gridworld()
        >>> v = policy_evaluation(mdp, mdp.uniform_policy(), 1.0).V
        >>> new_pi, stable = policy_improvement(mdp, v, 1.0)
        >>> int(new_pi[1].argmax()), stable  # next to the corner: go left
        (3, False)
    """
    Q = q_from_v(mdp, V, gamma)
    greedy = greedy_policy(Q)
    if pi is None:
        return greedy, False
    pi = mdp.validate_policy(pi)
    old_action = pi.argmax(axis=1)
    best = Q.max(axis=1)
    # Keep the old action wherever it is still within atol of the best (Exercise 4.4).
    keep = Q[np.arange(mdp.n_states), old_action] >= best - atol
    new_pi = np.where(keep[:, None], np.eye(mdp.n_actions)[old_action], greedy)
    return new_pi, bool(keep.all())


# ---------------------------------------------------------------------------- §4.3
def policy_iteration(
    mdp: TabularMDP,
    gamma: float,
    theta: float = 1e-8,
    in_place: bool = True,
    pi: np.ndarray | None = None,
    max_iterations: int = 1_000,
    max_sweeps: int = 10_000,
    atol: float | None = None,
) -> PolicyIterationResult:
    """§4.3, Policy Iteration (using iterative policy evaluation) for estimating pi ≈ pi*.

    Pseudocode (in our words):

    1. Initialisation: any V and any deterministic policy pi.
    2. Policy evaluation: make V ≈ v_pi with :func:`policy_evaluation` (warm-started from the
       previous V).
    3. Policy improvement: make pi greedy with respect to V (:func:`policy_improvement`); if
       no action changed, stop and return V and pi; otherwise go to 2.

    The first action of every state is the default initial policy. It must terminate when
    gamma = 1 (in the gambler's problem every stake does; in the grid world "up" from the
    top row does not, so pass a policy such as ``mdp.uniform_policy()`` there).

    Args:
        mdp: the model.
        gamma: discount rate in [0, 1].
        theta: accuracy of each policy evaluation (> 0).
        in_place: in-place (True) or two-array (False) evaluation sweeps.
        pi: initial policy; a stochastic one is evaluated first and then made greedy.
        max_iterations: give up after this many improvement steps (never reached when the
            evaluations are accurate: each step strictly improves the policy).
        max_sweeps: sweep limit of each evaluation.
        atol: improvement threshold of :func:`policy_improvement`; by default ``1000 *
            theta``, well above the evaluation error yet far below any real difference.

    Returns:
        PolicyIterationResult with ``V``, ``policy``, ``iterations``, ``sweeps``, ``deltas``,
        ``error_bound`` and ``policies``.

    Example:
        >>> from sutton.models import frozen_lake
        >>> result = policy_iteration(frozen_lake(), gamma=0.99)
        >>> round(float(result.V[0]), 3), result.iterations
        (0.542, 7)
    """
    _check_gamma_theta(gamma, theta)
    atol = 1000 * theta if atol is None else atol
    # 1. Initialization
    pi = np.eye(mdp.n_actions)[np.zeros(mdp.n_states, dtype=int)] if pi is None else mdp.validate_policy(pi)
    V = np.zeros(mdp.n_states)
    deltas: list[float] = []
    policies = []
    for _ in range(max_iterations):
        # 2. Policy evaluation
        evaluation = policy_evaluation(mdp, pi, gamma, theta, in_place, max_sweeps, V=V)
        V = evaluation.V
        deltas.extend(evaluation.deltas)
        # 3. Policy improvement
        pi, policy_stable = policy_improvement(mdp, V, gamma, pi if _is_deterministic(pi) else None, atol)
        policies.append(pi.argmax(axis=1))
        if policy_stable:
            break
    else:
        raise ConvergenceError(f"policy_iteration: policy still changing after {max_iterations} improvement steps")
    # V is within eps of v_pi and pi is greedy for V (to atol), so |V - v*| <= ((1+gamma) eps + atol) / (1 - gamma).
    eps = evaluation.error_bound
    bound = math.inf if gamma == 1 else ((1 + gamma) * eps + atol) / (1 - gamma)
    return PolicyIterationResult(
        V=V,
        policy=pi,
        iterations=len(policies),
        sweeps=len(deltas),
        deltas=np.array(deltas),
        error_bound=bound,
        policies=np.array(policies),
    )


# ---------------------------------------------------------------------------- §4.4
def value_iteration(
    mdp: TabularMDP,
    gamma: float,
    theta: float = 1e-8,
    in_place: bool = True,
    max_sweeps: int = 10_000,
    V: np.ndarray | None = None,
    record_history: bool = False,
) -> ValueIterationResult:
    """§4.4, Value Iteration, for estimating pi ≈ pi*.

    Pseudocode (in our words):

    1. Start from any V, with V(terminal) = 0.
    2. Repeat sweeps: for each s, remember v = V(s), replace V(s) by the best one-step
       look-ahead ``max_a sum_{s', r} p(s', r | s, a) [r + gamma V(s')]``, and track delta,
       the largest |v - V(s)|.
    3. Stop when delta < theta, and output the deterministic policy that is greedy with
       respect to V (ties to the lowest action index).

    Args:
        mdp: the model.
        gamma: discount rate in [0, 1].
        theta: stop when a sweep changes no value by ``theta`` or more; must be > 0.
        in_place: the box's in-place sweep (True) or the two-array sweep (False).
        max_sweeps: give up after this many sweeps with :class:`ConvergenceError`.
        V: initial values (zeros when omitted); terminal states are set to 0.
        record_history: keep V after every sweep in ``result.history`` (Figure 4.3).

    Returns:
        ValueIterationResult with ``V``, ``policy``, ``sweeps``, ``deltas``, ``error_bound``.

    Example:
        >>> from sutton.models import gridworld
        >>> result = value_iteration(gridworld(), gamma=1.0)
        >>> result.V.reshape(4, 4)[0]
        array([ 0., -1., -2., -3.])
    """
    _check_gamma_theta(gamma, theta)
    _check_sweeps(max_sweeps)
    # Initialize V(s) arbitrarily, and V(terminal) = 0
    V = _initial_values(mdp, V)
    history = [V.copy()] if record_history else None
    deltas = []
    actions = _action_outcomes(mdp, gamma) if in_place else None
    lookahead = None if in_place else _discounted_lookahead(mdp, gamma)
    R_by_action = np.where(mdp.action_mask, mdp.R, -np.inf).T.copy()  # unavailable actions never win the max
    # Loop ... until delta < theta
    for _ in range(max_sweeps):
        if in_place:
            delta = _optimality_sweep_in_place(V, actions)
        else:
            delta = _optimality_sweep_two_array(V, R_by_action, lookahead)
        deltas.append(delta)
        if record_history:
            history.append(V.copy())
        if delta < theta:
            break
    else:
        _raise_not_converged("value_iteration", max_sweeps, delta, gamma)
    # Output a deterministic policy, greedy with respect to V
    policy = greedy_policy(q_from_v(mdp, V, gamma))
    return ValueIterationResult(
        V=V,
        policy=policy,
        sweeps=len(deltas),
        deltas=np.array(deltas),
        error_bound=_error_bound(gamma, deltas[-1]),
        history=None if history is None else np.array(history),
    )


def _optimality_sweep_in_place(V, actions) -> float:
    """One sweep of the box: V(s) <- max_a sum p [r + gamma V(s')], each state in turn.

    ``actions[s]`` lists, per available action, ``(R(s, a), [(gamma * p, s'), ...])``.
    """
    values = V.tolist()
    delta = 0.0
    for s, state_actions in enumerate(actions):
        v = values[s]
        # V(s) <- max_a sum_{s',r} p(s',r|s,a) [r + gamma V(s')]
        best = -math.inf
        for r, outcomes in state_actions:
            q = r
            for gamma_p, s_next in outcomes:
                q += gamma_p * values[s_next]
            if q > best:
                best = q
        values[s] = best
        # delta <- max(delta, |v - V(s)|)
        change = best - v if best > v else v - best
        if change > delta:
            delta = change
    V[:] = values
    return delta


def _optimality_sweep_two_array(V, R_by_action, lookahead) -> float:
    """One sweep from the old values only, for all states at once: V_{k+1} = max_a (R + gamma P V_k)."""
    v = V.copy()
    Q = lookahead(v)
    Q += R_by_action
    np.max(Q, axis=0, out=V)
    return float(np.abs(V - v).max())


# ---------------------------------------------------------------------------- helpers
def _expected_model(mdp: TabularMDP, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Average the model over pi: r_pi(s) = sum_a pi(a|s) R(s, a), and the weighted successors.

    ``weights[s, j]`` is the probability under pi of continuing from s to ``next_states[s, j]``.
    """
    r_pi = np.einsum("sa,sa->s", pi, mdp.R)
    weights = (pi[:, :, None] * mdp.next_probs).reshape(mdp.n_states, -1)
    next_states = mdp.next_states.reshape(mdp.n_states, -1)
    return r_pi, weights, next_states


def _successor_lists(weights: np.ndarray, next_states: np.ndarray) -> list:
    """Per state, the ``(weight, next_state)`` pairs with non-zero weight, as Python lists."""
    return [[(p, s2) for p, s2 in zip(w_s, n_s) if p > 0] for w_s, n_s in zip(weights.tolist(), next_states.tolist())]


def _discounted_policy_lookahead(mdp: TabularMDP, pi: np.ndarray, gamma: float, weights, next_states):
    """A function V -> gamma sum_{s'} P_pi(s'|s) V[s']: dense for small models, sparse for large."""
    if mdp.n_states <= _DENSE_MAX_STATES:
        rows = gamma * np.einsum("sa,sat->st", pi, mdp.P)
        return lambda V: rows @ V
    weights = gamma * weights
    return lambda V: np.einsum("sk,sk->s", weights, V[next_states])


def _discounted_lookahead(mdp: TabularMDP, gamma: float):
    """A function V -> gamma sum_{s'} P[s, a, s'] V[s'], laid out as (n_actions, n_states).

    With actions first, the max over actions reduces over rows, which numpy does several
    times faster than over the short last axis. Small models use one dense matrix product;
    large sparse ones (Taxi) gather their few successors.
    """
    n_states, n_actions = mdp.n_states, mdp.n_actions
    if n_states <= _DENSE_MAX_STATES:
        rows = gamma * mdp.P.transpose(1, 0, 2).reshape(n_actions * n_states, n_states)
        return lambda V: (rows @ V).reshape(n_actions, n_states)
    probs = gamma * mdp.next_probs.transpose(1, 0, 2)
    successors = np.ascontiguousarray(mdp.next_states.transpose(1, 0, 2))
    return lambda V: np.einsum("ask,ask->as", probs, V[successors])


def _action_outcomes(mdp: TabularMDP, gamma: float) -> list:
    """Per state, per available action: ``(R(s, a), [(gamma * probability, next_state), ...])``."""
    R, probs, successors = mdp.R.tolist(), (gamma * mdp.next_probs).tolist(), mdp.next_states.tolist()
    mask = mdp.action_mask.tolist()
    return [
        [
            (R[s][a], [(p, s2) for p, s2 in zip(probs[s][a], successors[s][a]) if p > 0])
            for a in range(mdp.n_actions)
            if mask[s][a]
        ]
        for s in range(mdp.n_states)
    ]


def _initial_values(mdp: TabularMDP, V: np.ndarray | None) -> np.ndarray:
    V = np.zeros(mdp.n_states) if V is None else np.array(V, dtype=float)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V must have shape ({mdp.n_states},), got {V.shape}")
    V[mdp.terminal] = 0.0
    return V


def _is_deterministic(pi: np.ndarray) -> bool:
    return bool(np.all((pi == 0) | (pi == 1)))


def _check_gamma_theta(gamma: float, theta: float) -> None:
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    if not theta > 0:
        raise ValueError(f"theta must be > 0, got {theta}")


def _check_sweeps(max_sweeps: int) -> None:
    if max_sweeps < 1:
        raise ValueError(f"max_sweeps must be at least 1, got {max_sweeps}")


def _error_bound(gamma: float, delta: float) -> float:
    return math.inf if gamma == 1 else gamma * delta / (1 - gamma)


def _raise_not_converged(name: str, max_sweeps: int, delta: float, gamma: float) -> None:
    hint = (
        " With gamma = 1 this happens when the policy never terminates from some states:"
        " their values keep changing. Use gamma < 1 or a policy that reaches a terminal state."
        if gamma == 1
        else " Raise max_sweeps or theta."
    )
    raise ConvergenceError(f"{name} did not converge: the last of {max_sweeps} sweeps still changed a value by {delta:.3g}.{hint}")
