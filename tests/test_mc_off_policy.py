"""Chapter 5, §5.5-5.7 (off-policy Monte Carlo): the boxes against exact answers.

Exact answers come from outside the code under test: the boxes' updates replayed by hand on the
very episodes the function played (recorded by a wrapper), linear solves of the Bellman equation
for q_pi, value iteration and policy evaluation on the exact Blackjack model, and closed-form
moments of the importance-sampling ratios. Statistical tests use fixed seeds; their tolerances
are z standard errors of the quantity tested, with the standard error computed exactly where the
test says so. Run against your own module with ``pytest tests/test_mc_off_policy.py --impl my_mc_off_policy.py``
(see ``python -m sutton exercise mc_off_policy``).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import sutton.envs
import sutton.mc_off_policy
from sutton.dp import policy_evaluation, q_from_v, value_iteration
from sutton.envs import EndlessEpisodeError
from sutton.experiments.ch05_importance_sampling import (
    all_left_episodes,
    exact_5_3,
    example_5_4,
    example_5_5,
    moment,
    ordinary_mse,
)
from sutton.mc_off_policy import _importance_sampling_curves, _OutcomeTables
from sutton.mdp import TabularMDP
from sutton.models import blackjack, gridworld

TERMINAL = 3
# Three states and a terminal one; loops (0 -> 0, 1 -> 0) make episodes of varied lengths.
SMALL = [
    [[(0.7, 1, 1.0, False), (0.3, 2, 0.5, False)], [(0.5, 0, -1.0, False), (0.5, TERMINAL, 2.0, True)]],
    [[(1.0, 2, 0.25, False)], [(0.6, 0, 0.5, False), (0.4, TERMINAL, -2.0, True)]],
    [[(0.5, TERMINAL, 3.0, True), (0.5, 1, -0.5, False)], [(1.0, TERMINAL, 1.0, True)]],
    [[(1.0, TERMINAL, 0.0, True)], [(1.0, TERMINAL, 0.0, True)]],
]
PI = np.array([[0.8, 0.2], [0.0, 1.0], [0.5, 0.5], [1.0, 0.0]])  # pi(0|1) = 0: some weights become 0
B = np.array([[0.5, 0.5], [0.5, 0.5], [0.3, 0.7], [0.5, 0.5]])


def small_mdp(initial=(1 / 3, 1 / 3, 1 / 3, 0.0)) -> TabularMDP:
    return TabularMDP(SMALL, initial=list(initial), name="small off-policy model")


class Recorder(gym.Wrapper):
    """Records every episode the function plays: ``episodes[i]`` = (steps [(S, A, R, S_next, terminated)], ...).

    A reset starts a new episode, so an episode cut by a time limit simply ends at the next reset.
    """

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[list[tuple]] = []
        self._S = None

    def reset(self, **kwargs):
        S, info = self.env.reset(**kwargs)
        self.episodes.append([])
        self._S = S
        return S, info

    def step(self, A):
        S_next, R, terminated, truncated, info = self.env.step(A)
        self.episodes[-1].append((int(self._S), int(A), float(R), int(S_next), bool(terminated)))
        self._S = S_next
        return S_next, R, terminated, truncated, info

    def played(self):
        return [episode for episode in self.episodes if episode]


def replay_prediction(episodes, pi, b, gamma, weighted, Q0, *, exit_early=None, ratio_of_A_t=False,
                      no_gamma=False, C_not_summed=False):
    """The §5.6 box (or its ordinary form) by hand on recorded episodes; the keywords plant known mistakes."""
    Q, C, N = Q0.copy(), np.zeros_like(Q0), np.zeros_like(Q0)
    exit_early = weighted if exit_early is None else exit_early
    for steps in episodes:
        last = steps[-1]
        G = 0.0 if last[4] else float(pi[last[3]] @ Q[last[3]])  # truncated: bootstrap from sum_a pi Q
        W = 1.0
        for S, A, R, _, _ in reversed(steps):
            G = (1.0 if no_gamma else gamma) * G + R
            if ratio_of_A_t:
                W *= pi[S, A] / b[S, A]
                if exit_early and W == 0:
                    break
            C[S, A] = W if C_not_summed else C[S, A] + W
            N[S, A] += 1
            Q[S, A] += W / C[S, A] * (G - Q[S, A]) if weighted else (W * G - Q[S, A]) / N[S, A]
            if not ratio_of_A_t:
                W *= pi[S, A] / b[S, A]
                if exit_early and W == 0:
                    break
    return Q, C


def replay_control(episodes, gamma, epsilon, Q0, *, exit_check=True, w_times_b=False, stale_pi=False,
                   no_w_in_step=False, b_greedy=False, no_gamma=False, W_kept=False):
    """The §5.7 box by hand on recorded episodes (b = the target pi of the episode's start made epsilon-soft).

    The keywords plant known mistakes, to name them in failure messages."""
    Q, C = Q0.copy(), np.zeros_like(Q0)
    pi = Q.argmax(axis=1)
    W = 1.0
    for steps in episodes:
        if b_greedy:
            b = [1 - epsilon + epsilon / Q.shape[1]] * len(steps)
        else:
            # b(A|s) of the target made epsilon-soft: epsilon / |A|, plus 1 - epsilon for pi(s) (argmax, lowest index)
            b = [epsilon / Q.shape[1] + (1 - epsilon if A == pi[S] else 0.0) for S, A, *_ in steps]
        last = steps[-1]
        G = 0.0 if last[4] else float(Q[last[3]].max())
        W = W if W_kept else 1.0
        for t in range(len(steps) - 1, -1, -1):
            S, A, R, _, _ = steps[t]
            G = (1.0 if no_gamma else gamma) * G + R
            C[S, A] += W
            Q[S, A] += (1.0 / C[S, A] if no_w_in_step else W / C[S, A]) * (G - Q[S, A])
            if not stale_pi:
                pi[S] = Q[S].argmax()
            if exit_check and A != pi[S]:
                break
            W = W * b[t] if w_times_b else W / b[t]
    return Q, C


def run_prediction(off_policy_mc_prediction, *args, **kwargs):
    """The student's off_policy_mc_prediction, with a division by zero explained (a weight-0 return added to C = 0)."""
    try:
        return off_policy_mc_prediction(*args, **kwargs)
    except ZeroDivisionError as error:
        raise AssertionError(f"off_policy_mc_prediction divided by zero ({error}): with weighted importance sampling "
                    "Q moves by W / C(S_t, A_t), and C is 0 only if a return of weight W = 0 was added; the walk "
                    "must exit once W = 0 (the box's 'while W != 0'). Ordinary importance sampling divides by "
                    "N(S_t, A_t), the number of returns, never by C.") from error


def _diagnose(Q, variants):
    for mistake, other in variants.items():
        if np.allclose(Q, other, rtol=0, atol=1e-9):
            return f" These are exactly the values of this mistake: {mistake}."
    return ""


# ---------------------------------------------------------------- §5.6 prediction, by replay
@pytest.mark.parametrize("weighted", [True, False], ids=["weighted", "ordinary"])
def test_prediction_is_the_importance_sampling_average_of_the_returns_it_played(impl, weighted):
    """Q(s, a) is the (weighted or ordinary) importance-sampling average of the returns after (s, a).

    The episodes the function played are recorded and the §5.6 box is replayed on them by hand: W
    is the product of pi/b over the steps AFTER t (Q(S_t, A_t) is conditioned on A_t), the weighted
    form divides by C = sum of W and may stop the walk when W = 0, the ordinary form divides by the
    number N of returns, those of weight 0 included. Floating-point order only: tolerance 1e-9.
    """
    env = Recorder(small_mdp().to_env())
    Q0 = np.zeros((4, 2))
    result = run_prediction(impl.off_policy_mc_prediction, env, PI, B, gamma=0.9, n_episodes=60, seed=3,
                            weighted=weighted)
    episodes = env.played()
    Q, C = replay_prediction(episodes, PI, B, 0.9, weighted, Q0)
    variants = {
        "the ratio includes pi(A_t|S_t) / b(A_t|S_t) of the action being valued (W updated before Q)":
            replay_prediction(episodes, PI, B, 0.9, weighted, Q0, ratio_of_A_t=True)[0],
        "G is not discounted by gamma": replay_prediction(episodes, PI, B, 0.9, weighted, Q0, no_gamma=True)[0],
        "the other importance sampling (weighted and ordinary swapped)":
            replay_prediction(episodes, PI, B, 0.9, not weighted, Q0)[0],
        "C(S_t, A_t) set to W instead of summing the weights (C <- C + W)":
            replay_prediction(episodes, PI, B, 0.9, weighted, Q0, C_not_summed=True)[0],
    }
    if not weighted:
        variants["ordinary importance sampling stopped the walk when W became 0, so the returns of weight 0 "
                 "were not averaged in"] = replay_prediction(episodes, PI, B, 0.9, False, Q0, exit_early=True)[0]
    kind = "weighted" if weighted else "ordinary"
    assert np.allclose(result.Q, Q, rtol=0, atol=1e-9), (
        f"{kind} importance sampling: replaying the §5.6 box on the {len(episodes)} episodes the function played "
        f"gives Q = {np.round(Q, 6).tolist()}, the function returned {np.round(result.Q, 6).tolist()} "
        f"(tolerance 1e-9). The box: W is the product of pi/b over the steps after t; weighted: C(S_t, A_t) <- "
        f"C(S_t, A_t) + W and Q moves by W / C(S_t, A_t) of its error; ordinary: by (W G - Q) / N(S_t, A_t)."
        f"{_diagnose(result.Q, variants)}")
    assert np.allclose(result.C, C, rtol=0, atol=1e-9), (
        f"{kind}: C(s, a) must be the sum of the weights W of the returns averaged into Q(s, a); replay gives "
        f"{np.round(C, 6).tolist()}, the function returned {np.round(result.C, 6).tolist()}")


def test_weighted_prediction_stops_the_walk_when_w_becomes_zero(impl):
    """The box's "while W != 0": with pi(0|1) = 0, every step before a (1, 0) has weight 0 and is skipped.

    The returns of weight 0 must change nothing in weighted importance sampling; N counts only the
    returns with W > 0 (result.N), so N(s, a) equals the number of visits whose later actions pi could take.
    """
    env = Recorder(small_mdp().to_env())
    result = run_prediction(impl.off_policy_mc_prediction, env, PI, B, gamma=0.9, n_episodes=60, seed=5)
    N = np.zeros((4, 2))
    for steps in env.played():
        W = 1.0
        for S, A, *_ in reversed(steps):
            if W == 0:
                break
            N[S, A] += 1
            W *= PI[S, A] / B[S, A]
    assert np.array_equal(np.asarray(result.N), N), (
        f"weighted importance sampling must exit the walk once W = 0 (all earlier returns have weight 0): the "
        f"returns with W > 0 are N = {N.astype(int).tolist()}, result.N = {np.asarray(result.N).astype(int).tolist()}")


def test_truncated_prediction_episodes_bootstrap_from_the_target_value(impl):
    """An episode cut by a time limit starts its walk from G = sum_a pi(a|S_T) Q(S_T, a), not 0 (truncation is
    not termination); a terminated one from 0. Replayed on the recorded episodes with max_episode_steps=2 and a
    random Q_init, so that a bootstrap from the terminal state would show (tolerance 1e-9)."""
    env = Recorder(small_mdp().to_env())
    Q0 = np.random.default_rng(7).uniform(-1, 1, size=(4, 2))  # the terminal state's Q is not 0 either
    result = impl.off_policy_mc_prediction(env, PI, B, gamma=0.9, n_episodes=60, seed=7, max_episode_steps=2,
                                           Q_init=Q0)
    episodes = env.played()
    assert any(not steps[-1][4] for steps in episodes) and any(steps[-1][4] for steps in episodes)
    Q, _ = replay_prediction(episodes, PI, B, 0.9, True, Q0)
    assert np.allclose(result.Q, Q, rtol=0, atol=1e-9), (
        f"with max_episode_steps=2 (truncation) and a random Q_init the replayed box gives "
        f"{np.round(Q, 6).tolist()}, the function {np.round(result.Q, 6).tolist()}: a truncated episode's G "
        "starts at sum_a pi(a|S_T) Q(S_T, a) (truncation is not termination), a terminated one's at 0 (no "
        "bootstrap at termination)")


def test_a_behaviour_policy_that_does_not_cover_pi_is_refused(impl):
    """Coverage: pi(a|s) > 0 needs b(a|s) > 0, or the returns of that action are never seen."""
    b = B.copy()
    b[2] = [1.0, 0.0]  # pi(1|2) = 0.5 but b(1|2) = 0
    try:
        impl.off_policy_mc_prediction(small_mdp().to_env(), PI, b, n_episodes=5, seed=0)
    except ValueError as error:
        assert "cover" in str(error), f"the ValueError must say that b does not cover pi; it says: {error}"
    else:
        raise AssertionError("pi(1|2) = 0.5 but b(1|2) = 0: the behaviour policy does not cover the target, and the "
                    "function must refuse it with a ValueError saying so ('does not cover'), naming the state")


@pytest.mark.parametrize("weighted", [True, False], ids=["weighted", "ordinary"])
def test_prediction_converges_to_q_pi(impl, weighted):
    """After 4,000 episodes each estimate is within 5 standard errors of the exact q_pi (a linear solve).

    The standard errors come from the weights W and returns G that each pair's estimate averages (taken
    from the recorded episodes): sqrt(sum W^2 (G - q)^2) / sum W for the weighted average (the delta
    method), sqrt(sum (W G - q)^2) / N for the ordinary one, plus 0.02 for a weighted average's O(1/N) bias.
    """
    mdp = small_mdp()
    env = Recorder(mdp.to_env())
    result = impl.off_policy_mc_prediction(env, PI, B, gamma=0.9, n_episodes=4000, seed=11, weighted=weighted)
    q = q_from_v(mdp, policy_evaluation(mdp, PI, 0.9, theta=1e-13).V, 0.9)
    samples = {}
    for steps in env.played():
        G, W = 0.0, 1.0
        for S, A, R, _, _ in reversed(steps):
            G = 0.9 * G + R
            samples.setdefault((S, A), []).append((W, G))
            W *= PI[S, A] / B[S, A]
    for (S, A), pairs in samples.items():
        W, G = np.array(pairs).T
        if weighted:
            se = math.sqrt(np.sum(W**2 * (G - q[S, A]) ** 2)) / W.sum() + 0.02 if W.sum() > 0 else math.inf
        else:
            se = math.sqrt(np.sum((W * G - q[S, A]) ** 2)) / len(W)
        assert abs(result.Q[S, A] - q[S, A]) <= 5 * se, (
            f"{'weighted' if weighted else 'ordinary'}: Q({S}, {A}) = {result.Q[S, A]:.4f} but q_pi({S}, {A}) = "
            f"{q[S, A]:.4f}: off by more than 5 standard errors = {5 * se:.4f} ({len(W)} returns)")


# ---------------------------------------------------------------- §5.7 control, by replay
def _control_run(off_policy_mc_control, seed=2, n_episodes=80, max_episode_steps=None):
    env = Recorder(small_mdp().to_env())
    Q0 = np.random.default_rng(seed).uniform(-1, 1, size=(4, 2))  # distinct values: no ties to break
    result = off_policy_mc_control(env, gamma=0.9, n_episodes=n_episodes, epsilon=0.3, seed=seed, Q_init=Q0,
                                        max_episode_steps=max_episode_steps)
    return result, env.played(), Q0


def test_control_weights_by_one_over_b_and_exits_at_the_first_non_greedy_action(impl):
    """The §5.7 box replayed by hand on the episodes the function played: W = W / b(A_t|S_t), with b the
    epsilon-greedy policy of the episode's Q, and the walk exits as soon as A_t is not pi(S_t), the greedy
    action just after Q(S_t, A_t) was updated. Random distinct Q_init, so no ties. Tolerance 1e-9.
    """
    result, episodes, Q0 = _control_run(impl.off_policy_mc_control)
    Q, C = replay_control(episodes, 0.9, 0.3, Q0)
    variants = {
        "no exit when A_t is not the greedy pi(S_t): the walk went on to earlier steps":
            replay_control(episodes, 0.9, 0.3, Q0, exit_check=False)[0],
        "W multiplied by b(A_t|S_t) instead of divided by it": replay_control(episodes, 0.9, 0.3, Q0,
                                                                              w_times_b=True)[0],
        "pi(S_t) not updated to argmax Q(S_t, .) inside the walk (a stale greedy pi decides the exit)":
            replay_control(episodes, 0.9, 0.3, Q0, stale_pi=True)[0],
        "the step size is 1 / C(S_t, A_t) instead of W / C(S_t, A_t)":
            replay_control(episodes, 0.9, 0.3, Q0, no_w_in_step=True)[0],
        "b(A_t|S_t) taken as the greedy action's probability 1 - epsilon + epsilon / |A| for every action":
            replay_control(episodes, 0.9, 0.3, Q0, b_greedy=True)[0],
        "G is not discounted by gamma": replay_control(episodes, 0.9, 0.3, Q0, no_gamma=True)[0],
        "W is not reset to 1 at the start of each episode": replay_control(episodes, 0.9, 0.3, Q0, W_kept=True)[0],
    }
    assert np.allclose(result.Q, Q, rtol=0, atol=1e-9), (
        f"replaying the §5.7 box on the {len(episodes)} episodes the function played gives "
        f"Q = {np.round(Q, 6).tolist()}, the function returned {np.round(result.Q, 6).tolist()} (tolerance 1e-9)."
        f"{_diagnose(result.Q, variants)}")
    assert np.allclose(result.C, C, rtol=0, atol=1e-9), (
        f"C(s, a) must accumulate the weights W: replay gives {np.round(C, 6).tolist()}, the function "
        f"{np.round(result.C, 6).tolist()}")
    greedy = np.eye(2)[Q.argmax(axis=1)]
    assert np.array_equal(result.policy, greedy), (
        f"result.policy must be one-hot greedy in Q: {result.policy.tolist()} vs {greedy.tolist()}")


def test_control_truncated_episodes_bootstrap_and_terminated_ones_do_not(impl):
    """A time limit (max_episode_steps=2) cuts episodes: their walk starts from max_a Q(S_T, a); a terminated
    episode's from 0 (the terminal state's Q_init is not 0 here, so bootstrapping at termination shows)."""
    result, episodes, Q0 = _control_run(impl.off_policy_mc_control, seed=4, max_episode_steps=2)
    assert any(not steps[-1][4] for steps in episodes) and any(steps[-1][4] for steps in episodes)
    Q, _ = replay_control(episodes, 0.9, 0.3, Q0)
    assert np.allclose(result.Q, Q, rtol=0, atol=1e-9), (
        f"with max_episode_steps=2 the replayed box gives {np.round(Q, 6).tolist()}, the function "
        f"{np.round(result.Q, 6).tolist()}: truncation must bootstrap (G = max_a Q(S_T, a)) and termination "
        "must not (G = 0)")


def test_control_behaviour_policy_is_soft_and_explores_with_epsilon(impl):
    """b is epsilon-greedy: in one-step episodes (action 0 earns +1, action 1 earns -1, Q_init = the same, so
    action 0 stays greedy) the other action is taken with probability epsilon / 2 = 0.15 (5 standard errors
    of 2,000 draws)."""
    mdp = TabularMDP([[[(1.0, 1, 1.0, True)], [(1.0, 1, -1.0, True)]], [[(1.0, 1, 0.0, True)]] * 2],
                     initial=[1.0, 0.0])
    env = Recorder(mdp.to_env())
    impl.off_policy_mc_control(env, n_episodes=2000, epsilon=0.3, seed=0, Q_init=np.array([[1.0, -1.0], [0.0, 0.0]]))
    actions = np.array([steps[0][1] for steps in env.played()])
    rate, se = actions.mean(), math.sqrt(0.15 * 0.85 / len(actions))
    assert abs(rate - 0.15) <= 5 * se, (
        f"the behaviour policy took the non-greedy action in {rate:.3f} of {len(actions)} episodes; epsilon-greedy "
        f"with epsilon = 0.3 and 2 actions takes it with probability 0.15 (5 SE = {5 * se:.3f}): is b soft?")


def test_control_learns_the_optimal_policy_of_a_grid_world(impl):
    """On the 4x4 grid world of Example 4.1 (time limit 100) the greedy target reaches an optimal action in
    every state (value iteration's, up to ties) after 3,000 episodes with epsilon = 0.3 and a pessimistic
    Q_init = -20 (below every true value, so no untried action looks better than a tried one)."""
    mdp = gridworld()
    result = impl.off_policy_mc_control(mdp.to_env(max_episode_steps=100), n_episodes=3000, epsilon=0.3, seed=0,
                                        Q_init=-20.0)
    q_star = q_from_v(mdp, value_iteration(mdp, 1.0, theta=1e-12).V, 1.0)
    A = np.asarray(result.policy).argmax(axis=1)
    wrong = [s for s in range(1, 15) if q_star[s, A[s]] < q_star[s].max() - 1e-9]
    assert not wrong, f"the learned greedy policy is not optimal in states {wrong} (actions {A[wrong].tolist()})"


ENDLESS_HINT = (
    "an episode with no time limit must stop after sutton.envs.MAX_EPISODE_STEPS steps with "
    "sutton.envs.EndlessEpisodeError. This test lowers sutton.envs.MAX_EPISODE_STEPS to 10,000: read it as "
    "sutton.envs.MAX_EPISODE_STEPS when your function runs (not a copy made at import)"
)


@pytest.mark.time_limit(30, ENDLESS_HINT)
@pytest.mark.parametrize("algorithm", ["off_policy_mc_prediction", "off_policy_mc_control"])
def test_an_episode_that_never_ends_raises_instead_of_hanging(impl, algorithm, monkeypatch):
    """A model that never terminates and no time limit: the package's one EndlessEpisodeError, not a hang."""
    monkeypatch.setattr(sutton.envs, "MAX_EPISODE_STEPS", 10_000)
    env = TabularMDP([[[(1.0, 0, 0.0, False)]]], name="endless loop").to_env()
    kwargs = {"pi": np.ones((1, 1)), "b": np.ones((1, 1))} if algorithm == "off_policy_mc_prediction" else {}
    with pytest.raises(EndlessEpisodeError):
        getattr(impl, algorithm)(env, gamma=1.0, n_episodes=3, seed=0, **kwargs)


@pytest.mark.parametrize("algorithm", ["off_policy_mc_prediction", "off_policy_mc_control"])
def test_same_seed_gives_identical_results(impl, algorithm):
    kwargs = {"pi": PI, "b": B} if algorithm == "off_policy_mc_prediction" else {}
    first, second = (getattr(impl, algorithm)(small_mdp().to_env(), gamma=0.9, n_episodes=200, seed=9, **kwargs)
                     for _ in range(2))
    assert np.array_equal(first.Q, second.Q, equal_nan=True) and np.array_equal(first.C, second.C, equal_nan=True), (
        "the same seed gave other Q or C")


def test_bad_arguments_are_refused(impl):
    with pytest.raises(ValueError, match="epsilon"):
        impl.off_policy_mc_control(small_mdp().to_env(), epsilon=0.0, n_episodes=5)
    with pytest.raises(ValueError, match="gamma"):
        impl.off_policy_mc_prediction(small_mdp().to_env(), PI, B, gamma=1.5, n_episodes=5)
    with pytest.raises(TypeError, match="Discrete"):
        impl.off_policy_mc_control(gym.make("CartPole-v1"), n_episodes=5)


def test_results_save_and_load_exactly(impl, tmp_path):
    result = impl.off_policy_mc_control(small_mdp().to_env(), gamma=0.9, n_episodes=50, seed=1)
    loaded = type(result).load(result.save(tmp_path / "control"))
    assert np.array_equal(loaded.Q, result.Q) and np.array_equal(loaded.C, result.C)


# ---------------------------------------------------------------- Blackjack control (the Figure 5.2 policy)
@pytest.mark.slow
def test_control_reaches_the_optimal_blackjack_policy_and_game_value(impl):
    """3,000,000 episodes with epsilon = 0.2 on the exact Blackjack model: the learned policy's exact game value
    (policy evaluation on the model) is within 0.002 of the optimum -0.04311, and every state where it differs
    from value iteration's policy (Figure 5.2) is a near-tie: the exact gap |q*(s, stick) - q*(s, hit)| is within
    3.5 sqrt(1 / C(s, stick) + 1 / C(s, hit)). Returns lie in [-1, 1], so sqrt(1 / C) is the standard error of a
    mean of C returns of weight 1 (unequal weights W >= 1 make the true one larger: the rule is strict), and 3.5 is
    the one-sided normal quantile of 5% spread over the 210 decision states (Bonferroni, 3.49), the rule of the
    experiment book-5.7-off-policy-control.

    Seeds 0 to 2 of the reference differ at 0, 2 and 0 states, all near-ties by this rule, and lose 0.0000,
    0.0004 and 0.0000 per game: the tolerance 0.002 is five times the worst of them.
    """
    mdp = blackjack()
    result = impl.off_policy_mc_control(mdp.to_env(), n_episodes=3_000_000, epsilon=0.2, seed=0)
    optimum = value_iteration(mdp, 1.0, theta=1e-12)
    q_star = q_from_v(mdp, optimum.V, 1.0)
    learned = policy_evaluation(mdp, result.policy, 1.0, theta=1e-12).V
    loss = float(mdp.initial @ (optimum.V - learned))
    assert loss <= 0.002, (
        f"the learned policy's exact game value is {float(mdp.initial @ learned):.5f}, {loss:.5f} below the optimum "
        f"{float(mdp.initial @ optimum.V):.5f} (tolerance 0.002)")
    A, C = np.asarray(result.policy).argmax(axis=1), np.asarray(result.C)
    for s in np.flatnonzero(A[:210] != optimum.policy.argmax(axis=1)[:210]):
        gap = abs(q_star[s, 0] - q_star[s, 1])
        bound = 3.5 * math.sqrt(1 / max(C[s, 0], 1.0) + 1 / max(C[s, 1], 1.0))
        assert gap <= bound, (
            f"at {mdp.labels[s]} the learned policy {('sticks', 'hits')[A[s]]}, but the optimal action is better by "
            f"{gap:.4f}, more than the noise bound 3.5 sqrt(1/C(s, stick) + 1/C(s, hit)) = {bound:.4f}: not a near-tie")


# ---------------------------------------------------------------- the fast path of Figures 5.3 and 5.4
def _start_only(mdp: TabularMDP, start: int) -> TabularMDP:
    initial = np.zeros(mdp.n_states)
    initial[start] = 1.0
    return TabularMDP(mdp.transitions, initial=initial, labels=mdp.labels, name=mdp.name)


def test_fast_importance_sampling_equals_the_box_on_the_same_episodes():
    """The vectorised estimators of Figure 5.3 agree with the §5.6 box on the episodes the box played.

    For a deterministic pi, the weighted estimate of v_pi(s) from whole-episode ratios is the box's
    Q(s, pi(s)) (episodes whose first action pi would not take have ratio 0); the ordinary one is
    (pi(a|s) / b(a|s)) N(s, a) / n Q(s, a) with the box's ordinary Q (the first ratio factor and the
    counts). The episodes are Blackjack hands from (13, usable ace, dealer 2) under the uniform b;
    the box's episodes are recorded and their (rho, G) fed to the fast path's estimator.
    """
    mdp, pi, b, start = example_5_4()
    for weighted in (True, False):
        env = Recorder(_start_only(mdp, start).to_env())
        box = sutton.mc_off_policy.off_policy_mc_prediction(env, pi, b, n_episodes=3000, seed=1, weighted=weighted)
        episodes = env.played()
        rho = np.array([np.prod([pi[S, A] / b[S, A] for S, A, *_ in steps]) for steps in episodes])
        G = np.array([sum(R for _, _, R, _, _ in steps) for steps in episodes])
        ordinary, weighted_estimate, _ = sutton.mc_off_policy._estimates(rho[None], G[None])
        A = int(pi[start].argmax())
        if weighted:
            assert weighted_estimate[0, -1] == pytest.approx(box.Q[start, A], abs=1e-12)
        else:
            expected = pi[start, A] / b[start, A] * box.N[start, A] / len(episodes) * box.Q[start, A]
            assert ordinary[0, -1] == pytest.approx(expected, abs=1e-12)


def test_fast_episodes_have_the_exact_distribution_of_rho_and_g():
    """The vectorised episodes of the model: E_b[rho G] = v_pi, E_b[rho] = 1, E_b[G] = v_b (exact, by policy
    evaluation), each mean over 200,000 episodes within 5 exact standard errors (from moment())."""
    mdp, pi, b, start = example_5_4()
    rho, G = _OutcomeTables(mdp, pi, b).episodes(start, 200_000, np.random.default_rng(0), 1.0)
    v_pi = policy_evaluation(mdp, pi, 1.0, theta=1e-14).V[start]
    v_b = policy_evaluation(mdp, b, 1.0, theta=1e-14).V[start]
    checks = {
        "rho G": (rho * G, v_pi, moment(mdp, pi, b, start, 2, 2)),
        "rho": (rho, 1.0, moment(mdp, pi, b, start, 2, 0)),
        "G": (G, v_b, moment(mdp, b, b, start, 0, 2)),
    }
    for name, (x, mean, second) in checks.items():
        se = math.sqrt((second - mean**2) / len(x))
        assert abs(x.mean() - mean) <= 5 * se, f"mean of {name} = {x.mean():.5f}, exact {mean:.5f}, 5 SE = {5 * se:.5f}"


def test_fast_curves_are_reproducible_and_chunking_changes_nothing(monkeypatch):
    mdp, pi, b, start = example_5_4()
    one = _importance_sampling_curves(mdp, pi, b, start, 3, 500, np.random.default_rng(2))
    again = _importance_sampling_curves(mdp, pi, b, start, 3, 500, np.random.default_rng(2))
    assert all(np.array_equal(x, y) for x, y in zip(one, again))
    checkpoints = np.array([1, 7, 100, 500])
    picked = _importance_sampling_curves(mdp, pi, b, start, 3, 500, np.random.default_rng(2), checkpoints=checkpoints)
    assert np.array_equal(picked[1], one[1][:, checkpoints - 1])
    assert np.array_equal(picked[2], one[2][:, checkpoints - 1])


def test_figure_5_3_true_value_is_exact_and_near_the_books():
    """v_pi(13, usable ace, dealer 2) from the exact model, against the book's -0.27726 (its own estimate from
    10^8 episodes, whose standard error is sqrt(Var(rho G) / 10^8) ~ 3e-4 for ordinary sampling)."""
    exact = exact_5_3()
    assert exact["v"] == pytest.approx(-0.2772042, abs=1e-7)
    assert exact["raw"][1] == pytest.approx(exact["v"], abs=1e-12)  # E_b[rho G] = v_pi: the recursion agrees
    assert abs(exact["v"] - (-0.27726)) < 3 * math.sqrt((exact["raw"][2] - exact["v"] ** 2) / 1e8)


def test_figure_5_3_curves_match_the_exact_ordinary_error_and_the_weighted_asymptote():
    """100 runs x 10,000 episodes, the book's scale (the experiment's own numbers, seed 0).

    Ordinary IS: the 100-run mean squared error after n episodes is within 4 of its exact standard
    deviations (from the fourth moment of rho G, see ordinary_mse) of Var(rho G) / n, at n = 10, 100,
    1000 and 10000. Weighted IS: within a factor 1 -/+ 4 sqrt(2 / 100) of E_b[rho^2 (G - v)^2] / n at
    n = 1000 and 10000 (a 100-run mean of squared near-Gaussian errors), and below the ordinary error's
    expectation from n = 10 on (the book's point).
    """
    exact = exact_5_3()
    mdp, pi, b, start = example_5_4()
    n = np.array([10, 100, 1000, 10000])
    _, ordinary, weighted = _importance_sampling_curves(mdp, pi, b, start, 100, 10_000, np.random.default_rng(0),
                                                        checkpoints=n)
    expected, sd = ordinary_mse(exact["raw"], n, 100)
    measured = ((ordinary - exact["v"]) ** 2).mean(axis=0)
    assert np.all(np.abs(measured - expected) <= 4 * sd), (measured, expected, sd)
    weighted_mse = ((weighted - exact["v"]) ** 2).mean(axis=0)
    asymptote = exact["weighted_variance"] / n
    assert np.all(np.abs(weighted_mse[2:] / asymptote[2:] - 1) <= 4 * math.sqrt(2 / 100)), (weighted_mse, asymptote)
    assert np.all(weighted_mse < expected), (weighted_mse, expected)


def test_example_5_5_second_moment_diverges_and_the_sampler_has_the_exact_law():
    """Example 5.5: E_b[(rho G)^2] is infinite (the recursion diverges) while E_b[rho G] = v_pi = 1; the
    gap sampler of Figure 5.4 gives the law of rho G that playing the model's episodes gives: P(rho G > 0)
    = 1/11 and, given that, T geometric(0.55) (each checked within 5 standard errors)."""
    mdp, pi, b, start = example_5_5()
    assert moment(mdp, pi, b, start, 1, 1) == pytest.approx(1.0, abs=1e-9)
    assert moment(mdp, pi, b, start, 2, 2) == math.inf
    rho, G = _OutcomeTables(mdp, pi, b).episodes(start, 110_000, np.random.default_rng(0), 1.0)
    played = rho * G
    (index, T), = all_left_episodes(1, 110_000, np.random.default_rng(1))
    for name, share in (("model", np.mean(played > 0)), ("sampler", len(index) / 110_000)):
        se = math.sqrt((1 / 11) * (10 / 11) / 110_000)
        assert abs(share - 1 / 11) <= 5 * se, f"{name}: share of all-left episodes {share:.5f}, exact 1/11"
    for name, lengths in (("model", np.log2(played[played > 0])), ("sampler", T)):
        assert abs(lengths.mean() - 1 / 0.55) <= 5 * math.sqrt(0.45 / 0.55**2 / len(lengths)), name
