"""Chapter 4 (dynamic programming): the algorithms against exact answers.

Exact answers come from outside the code under test: a direct linear solve of the Bellman
equation, v_pi = (I - gamma P_pi)^-1 r_pi, and for the optimum a brute-force maximum over every
deterministic policy of a tiny MDP. Run against your own module with
``pytest tests/test_dp.py --impl my_dp.py`` (see ``python -m sutton exercise dp``).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from strategies import gammas, mdps
from sutton.models import gamblers_problem, gridworld


# ---------------------------------------------------------------- exact references
def exact_value(mdp, pi, gamma):
    """v_pi by a linear solve: (I - gamma P_pi) v = r_pi."""
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    r_pi = np.einsum("sa,sa->s", pi, mdp.R)
    return np.linalg.solve(np.eye(mdp.n_states) - gamma * P_pi, r_pi)


def brute_force_optimum(mdp, gamma):
    """v* as the state-wise maximum of v_pi over all deterministic policies (tiny MDPs only)."""
    eye = np.eye(mdp.n_actions)
    values = [exact_value(mdp, eye[list(actions)], gamma) for actions in itertools.product(range(mdp.n_actions), repeat=mdp.n_states)]
    return np.max(values, axis=0)


@st.composite
def random_policies(draw, mdp):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)


tiny_mdps = mdps(episodic=False, max_states=4, max_actions=3)
gammas_below_one = st.sampled_from([0.0, 0.5, 0.9])
thetas = st.sampled_from([1e-2, 1e-4, 1e-8])


# ---------------------------------------------------------------- policy evaluation
@given(st.data(), mdps(episodic=False), gammas_below_one, thetas, st.booleans())
def test_policy_evaluation_equals_linear_solve(impl, data, mdp, gamma, theta, in_place):
    """Iterative evaluation stops within the bound its stopping rule guarantees.

    A sweep is a gamma-contraction, so stopping at delta < theta leaves |V - v_pi| <=
    gamma theta / (1 - gamma); the result reports that bound and the true error must obey it.
    """
    pi = data.draw(random_policies(mdp))
    result = impl.policy_evaluation(mdp, pi, gamma, theta=theta, in_place=in_place)
    error = np.max(np.abs(result.V - exact_value(mdp, pi, gamma)))
    assert result.error_bound == pytest.approx(gamma * result.deltas[-1] / (1 - gamma))
    assert error <= result.error_bound + 1e-12
    assert result.deltas[-1] < theta and result.sweeps == len(result.deltas)


@given(st.data(), mdps(episodic=True))
def test_policy_evaluation_undiscounted_episodic(impl, data, mdp):
    """With gamma = 1 evaluation still converges when every step ends the episode with probability >= 0.1.

    Then P_pi has row sums <= 0.9, the sweep is a 0.9-contraction and |V - v_pi| <= 9 theta.
    """
    pi = data.draw(random_policies(mdp))
    result = impl.policy_evaluation(mdp, pi, 1.0, theta=1e-10)
    np.testing.assert_allclose(result.V, exact_value(mdp, pi, 1.0), atol=9e-10)


@given(st.data(), mdps(episodic=False), gammas_below_one)
def test_in_place_and_two_array_sweeps_agree(impl, data, mdp, gamma):
    """Both sweeps converge to the same v_pi, so they agree within the sum of their bounds."""
    pi = data.draw(random_policies(mdp))
    a = impl.policy_evaluation(mdp, pi, gamma, theta=1e-6, in_place=True)
    b = impl.policy_evaluation(mdp, pi, gamma, theta=1e-6, in_place=False)
    assert np.max(np.abs(a.V - b.V)) <= a.error_bound + b.error_bound + 1e-12


def test_in_place_needs_fewer_sweeps_on_the_gridworld(impl):
    """§4.1: the in-place sweep uses new values as soon as they exist, and converges faster here."""
    mdp = gridworld()
    a = impl.policy_evaluation(mdp, mdp.uniform_policy(), 1.0, theta=1e-6, in_place=True)
    b = impl.policy_evaluation(mdp, mdp.uniform_policy(), 1.0, theta=1e-6, in_place=False)
    assert a.sweeps < b.sweeps


# ---------------------------------------------------------------- Figure 4.1
FIGURE_4_1 = {  # the book's printed v_k of the equiprobable random policy, one decimal
    1: [0.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, 0.0],
    2: [0.0, -1.7, -2.0, -2.0, -1.7, -2.0, -2.0, -2.0, -2.0, -2.0, -2.0, -1.7, -2.0, -2.0, -1.7, 0.0],
    3: [0.0, -2.4, -2.9, -3.0, -2.4, -2.9, -3.0, -2.9, -2.9, -3.0, -2.9, -2.4, -3.0, -2.9, -2.4, 0.0],
    10: [0.0, -6.1, -8.4, -9.0, -6.1, -7.7, -8.4, -8.4, -8.4, -8.4, -7.7, -6.1, -9.0, -8.4, -6.1, 0.0],
}
V_INFINITY = [0, -14, -20, -22, -14, -18, -20, -20, -20, -20, -18, -14, -22, -20, -14, 0]
# The greedy arrows of the figure's last grid (0 up, 1 right, 2 down, 3 left); ties show every arrow.
GREEDY_ARROWS = {1: {3}, 2: {3}, 3: {2, 3}, 4: {0}, 5: {0, 3}, 6: {2, 3}, 7: {2},
                 8: {0}, 9: {0, 1}, 10: {1, 2}, 11: {2}, 12: {0, 1}, 13: {1}, 14: {1}}


def round_as_printed(values):
    """The book rounds to one decimal with halves going up: v_2 = -1.75 is printed -1.7."""
    return np.floor(10 * np.asarray(values) + 0.5) / 10 + 0.0


def test_figure_4_1_values_as_printed(impl):
    """The two-array sweeps of the random policy reproduce the book's v_k to the printed decimal."""
    mdp = gridworld()
    result = impl.policy_evaluation(mdp, mdp.uniform_policy(), 1.0, theta=1e-10, in_place=False, record_history=True)
    for k, printed in FIGURE_4_1.items():
        np.testing.assert_array_equal(round_as_printed(result.history[k]), printed)
    np.testing.assert_array_equal(np.round(result.V) + 0.0, V_INFINITY)
    assert np.all(result.history[0] == 0)


def test_figure_4_1_greedy_policy(impl):
    """Acting greedily on v_pi of the random policy gives the figure's arrows (ties included)."""
    mdp = gridworld()
    V = np.array(V_INFINITY, dtype=float)
    Q = impl.q_from_v(mdp, V, 1.0)
    for s, arrows in GREEDY_ARROWS.items():
        assert set(np.flatnonzero(np.isclose(Q[s], Q[s].max()))) == arrows
    new_pi, stable = impl.policy_improvement(mdp, V, 1.0)
    assert all(int(new_pi[s].argmax()) in arrows for s, arrows in GREEDY_ARROWS.items())


# ---------------------------------------------------------------- q, improvement
@given(mdps(episodic=False), gammas)
def test_q_from_v_is_one_step_lookahead(impl, mdp, gamma):
    """q(s, a) = sum over outcomes of p [r + gamma V(s') (0 if terminated)], from the outcome lists."""
    V = np.arange(mdp.n_states, dtype=float)
    Q = impl.q_from_v(mdp, V, gamma)
    for s in range(mdp.n_states):
        for a in range(mdp.n_actions):
            expected = sum(p * (r + (0.0 if done else gamma * V[s2])) for p, s2, r, done in mdp.transitions[s][a])
            assert Q[s, a] == pytest.approx(expected, abs=1e-12)


@given(st.data(), mdps(episodic=False), gammas_below_one)
def test_policy_improvement_never_lowers_a_value(impl, data, mdp, gamma):
    """Policy improvement theorem (§4.2): the greedy policy of v_pi is at least as good in every state."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    pi = np.eye(mdp.n_actions)[rng.integers(mdp.n_actions, size=mdp.n_states)]
    v_old = exact_value(mdp, pi, gamma)
    new_pi, stable = impl.policy_improvement(mdp, v_old, gamma, pi)
    v_new = exact_value(mdp, new_pi, gamma)
    assert np.all(v_new >= v_old - 1e-9)
    assert np.allclose(new_pi.sum(axis=1), 1) and set(np.unique(new_pi)) <= {0.0, 1.0}
    if stable:
        np.testing.assert_array_equal(new_pi, pi)


# ---------------------------------------------------------------- optimal control
@given(tiny_mdps, gammas_below_one, st.booleans())
def test_value_iteration_reaches_v_star_within_its_bound(impl, mdp, gamma, in_place):
    """Value iteration ends within gamma delta / (1 - gamma) of v* (here found by brute force)."""
    v_star = brute_force_optimum(mdp, gamma)
    result = impl.value_iteration(mdp, gamma, theta=1e-8, in_place=in_place)
    assert np.max(np.abs(result.V - v_star)) <= result.error_bound + 1e-12


@given(tiny_mdps, gammas_below_one, st.booleans())
def test_greedy_policies_of_vi_and_pi_achieve_v_star(impl, mdp, gamma, in_place):
    """The policies returned by value iteration and policy iteration are optimal.

    The greedy policy of a V within eps of v* loses at most 2 gamma eps / (1 - gamma); with
    theta = 1e-10 that is far below 1e-6.
    """
    v_star = brute_force_optimum(mdp, gamma)
    vi = impl.value_iteration(mdp, gamma, theta=1e-10, in_place=in_place)
    pi = impl.policy_iteration(mdp, gamma, theta=1e-10, in_place=in_place)
    np.testing.assert_allclose(exact_value(mdp, vi.policy, gamma), v_star, atol=1e-6)
    np.testing.assert_allclose(exact_value(mdp, pi.policy, gamma), v_star, atol=1e-6)
    np.testing.assert_allclose(pi.V, vi.V, atol=1e-6)
    assert np.max(np.abs(pi.V - v_star)) <= pi.error_bound + 1e-12


@given(mdps(episodic=False, max_states=8), gammas_below_one)
def test_bellman_optimality_residual_is_small(impl, mdp, gamma):
    """At the fixed point v* = max_a q(s, a); value iteration's V satisfies it to about theta."""
    result = impl.value_iteration(mdp, gamma, theta=1e-9)
    residual = np.max(np.abs(impl.q_from_v(mdp, result.V, gamma).max(axis=1) - result.V))
    assert residual <= 1e-9


@given(st.data(), mdps(episodic=False, max_states=8), gammas_below_one)
def test_v_star_dominates_every_policy(impl, data, mdp, gamma):
    """No policy, stochastic or not, beats v* in any state."""
    pi = data.draw(random_policies(mdp))
    v_star = impl.value_iteration(mdp, gamma, theta=1e-10).V
    assert np.all(exact_value(mdp, pi, gamma) <= v_star + 1e-8)


@given(mdps(episodic=True, max_states=8))
def test_undiscounted_episodic_optimum(impl, mdp):
    """With gamma = 1 and sure termination, value and policy iteration still find v*."""
    vi = impl.value_iteration(mdp, 1.0, theta=1e-11)
    pi = impl.policy_iteration(mdp, 1.0, theta=1e-11)
    np.testing.assert_allclose(exact_value(mdp, pi.policy, 1.0), exact_value(mdp, vi.policy, 1.0), atol=1e-8)


def test_policy_iteration_terminates_with_equally_good_actions(impl):
    """Exercise 4.4: two identical actions everywhere must not make policy iteration switch forever."""
    from sutton.mdp import TabularMDP

    same = [(0.5, 1, 1.0, False), (0.5, 0, 0.0, True)]
    mdp = TabularMDP([[same, list(same)], [[(1.0, 0, -1.0, False)], [(1.0, 0, -1.0, False)]]])
    result = impl.policy_iteration(mdp, 0.9, theta=1e-12)
    assert result.iterations <= 2
    np.testing.assert_allclose(result.V, exact_value(mdp, result.policy, 0.9), atol=1e-9)


def test_gamblers_problem_bold_play_values(impl):
    """For p_h < 1/2 bold play is optimal, so v*(25) = p^2, v*(50) = p, v*(75) = p + (1 - p) p."""
    p = 0.4
    V = impl.value_iteration(gamblers_problem(p), 1.0, theta=1e-12).V
    assert V[25] == pytest.approx(p**2, abs=1e-9)
    assert V[50] == pytest.approx(p, abs=1e-9)
    assert V[75] == pytest.approx(p + (1 - p) * p, abs=1e-9)
    assert V[0] == 0 and V[100] == 0


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("gamma", [-0.1, 1.5, float("nan")])
def test_gamma_outside_unit_interval_is_refused(impl, gamma):
    mdp = gridworld()
    with pytest.raises(ValueError, match="gamma"):
        impl.policy_evaluation(mdp, mdp.uniform_policy(), gamma)
    with pytest.raises(ValueError, match="gamma"):
        impl.value_iteration(mdp, gamma)


@pytest.mark.parametrize("theta", [0.0, -1e-3])
def test_non_positive_theta_is_refused(impl, theta):
    mdp = gridworld()
    with pytest.raises(ValueError, match="theta"):
        impl.policy_evaluation(mdp, mdp.uniform_policy(), 1.0, theta=theta)
    with pytest.raises(ValueError, match="theta"):
        impl.value_iteration(mdp, 1.0, theta=theta)


def test_malformed_policy_is_refused(impl):
    mdp = gridworld()
    with pytest.raises(ValueError, match="shape"):
        impl.policy_evaluation(mdp, np.full((16, 3), 1 / 3), 1.0)
    with pytest.raises(ValueError, match="sum"):
        impl.policy_evaluation(mdp, np.full((16, 4), 0.3), 1.0)


def test_non_terminating_policy_with_gamma_one_stops_with_an_error(impl):
    """Always 'up' never leaves the top row of the grid world: with gamma = 1 v_pi is -infinity there."""
    mdp = gridworld()
    always_up = np.eye(4)[np.zeros(16, dtype=int)]
    with pytest.raises(impl.ConvergenceError, match="never terminates"):
        impl.policy_evaluation(mdp, always_up, 1.0, max_sweeps=500)
