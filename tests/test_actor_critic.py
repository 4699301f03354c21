"""Chapter 13, §13.5 and §13.7: the actor-critic boxes, and Gaussian policies for continuous actions.

References come from outside the code under test: the boxes replayed by hand on a two-step
chain (every delta, trace and update written out); the exact value of the short corridor,
``J(p) = (2p - 4) / (p (1 - p))`` (``sutton.models.short_corridor_value``, checked against DP
in ``test_pg.py``); the normal density of the standard library (``statistics.NormalDist``);
central differences; and, on a one-step problem with reward ``-(a - c)^2``, the expected
policy gradient in closed form (derived in :func:`test_the_expected_gradient_of_a_gaussian_policy_is_the_closed_form`).

Run against your own module with ``pytest tests/test_actor_critic.py --impl my_actor_critic.py``
(see ``python -m sutton exercise actor_critic``): the two boxes come from the ``impl`` fixture;
the policies, values, features and REINFORCE are imported from the package.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_close, assert_equal
from test_pg import THETA_LEFT, central_difference, close, diagnosis, shared_features, two_step_chain

from sutton.approximation import LOG_STD_BOUNDS, GaussianLinearPolicy, LinearValue, SoftmaxLinearPolicy
from sutton.envs import EndlessEpisodeError
from sutton.features import (
    bias_features,
    general_features,
    per_action_features,
    short_corridor_features,
    state_features,
    tabular_features,
    tabular_state_features,
)
from sutton.mdp import TabularMDP
from sutton.models import SHORT_CORRIDOR_OPTIMUM, short_corridor, short_corridor_value
from sutton.pg import generate_episode, policy_gradient_estimate, reinforce, reinforce_with_baseline

ALGORITHMS = ["one_step_actor_critic", "actor_critic_traces"]
P_STAR, V_STAR = SHORT_CORRIDOR_OPTIMUM  # the best pi(right) in the short corridor, 0.586, and its value -11.66


def run_box(impl, name, env, policy, value, alpha_theta, alpha_w, gamma, n_episodes, lambdas=(0.5, 0.5), **kwargs):
    """Call either box with the same arguments (the traces box also takes ``lambdas``)."""
    if name == "one_step_actor_critic":
        return impl.one_step_actor_critic(env, policy, value, alpha_theta, alpha_w, gamma, n_episodes, **kwargs)
    return impl.actor_critic_traces(env, policy, value, alpha_theta, alpha_w, *lambdas, gamma, n_episodes, **kwargs)


class RecordAll(gym.Wrapper):
    """Remembers every action of every episode (a copy of each), so a test can replay the updates."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(np.array(action, copy=True) if np.ndim(action) else int(action))
        return self.env.step(action)


# ---------------------------------------------------------------- the one-step box, replayed by hand
#: The critic's initial weights on the chain s0 -> s1 -> s2 (terminal). w[2] belongs to the terminal state:
#: the box never reads it (v(terminal) = 0), so a nonzero value there shows a bootstrapped terminal.
W0 = np.array([-1.0, 0.5, 0.7])
THETA0 = np.array([0.3, -0.2, 0.1, 0.4])
GAMMA, ALPHA_THETA, ALPHA_W = 0.9, 0.3, 0.2

ONE_STEP_MISTAKES = {
    "I is never decayed (I stays 1: the actor's update lacks gamma^t)": {"decay": False},
    "I starts at gamma instead of 1": {"I0": GAMMA},
    "I is set to 1 once, before the first episode, and not reset in each episode": {"I_per_run": True},
    "v(terminal) is bootstrapped (the box takes v(S', w) = 0 when S' is terminal)": {"bootstrap_terminal": True},
    "delta is computed after the critic's update (the box computes it once, before w moves)": {"recompute": True},
    "delta without gamma (R + v(S', w) - v(S, w))": {"gamma_in_delta": False},
    "the critic moves with the wrong sign (w - alpha_w delta grad v)": {"w_sign": -1.0},
    "the actor moves against the gradient (theta - alpha_theta ...)": {"theta_sign": -1.0},
    "the step sizes are swapped (w with alpha_theta, theta with alpha_w)": {"swap": True},
}


def replay_chain(actions, n_episodes, lambdas=None, decay=True, I0=1.0, I_per_run=False, bootstrap_terminal=False,
                 recompute=False, gamma_in_delta=True, w_sign=1.0, theta_sign=1.0, swap=False, reset_traces=True,
                 I_in_trace=True, gamma_in_trace=True, swap_lambdas=False):
    """theta and w after the box (one-step, or with traces for ``lambdas``) on the chain, a mistake optionally planted.

    The chain: s0 -> s1 -> s2 (terminal) whatever the action; action a pays 1 + a. The critic is
    tabular (grad v(s, w) = e_s), the actor uses test_pg's shared features.
    """
    policy = SoftmaxLinearPolicy(shared_features(), theta=THETA0)
    w = W0.copy()
    alpha_theta, alpha_w = (ALPHA_W, ALPHA_THETA) if swap else (ALPHA_THETA, ALPHA_W)
    lambda_theta, lambda_w = (lambdas[::-1] if swap_lambdas else lambdas) if lambdas else (0.0, 0.0)
    decay_theta, decay_w = ((GAMMA if gamma_in_trace else 1.0) * lam for lam in (lambda_theta, lambda_w))
    actions = iter(actions)
    I = I0
    z_theta, z_w = np.zeros(4), np.zeros(3)
    for _ in range(n_episodes):
        if not I_per_run:
            I = I0
        if reset_traces:
            z_theta, z_w = np.zeros(4), np.zeros(3)
        for S in (0, 1):
            A, S_next = next(actions), S + 1
            R = 1.0 + A
            terminal = S_next == 2
            v_next = w[S_next] if (bootstrap_terminal or not terminal) else 0.0
            delta = R + (GAMMA if gamma_in_delta else 1.0) * v_next - w[S]
            grad_v = np.eye(3)[S]
            grad_pi = policy.grad_log_prob(S, A)
            z_w = decay_w * z_w + grad_v
            z_theta = decay_theta * z_theta + (I if I_in_trace else 1.0) * grad_pi
            w = w + w_sign * alpha_w * delta * z_w
            if recompute:
                v_next = w[S_next] if (bootstrap_terminal or not terminal) else 0.0
                delta = R + GAMMA * v_next - w[S]
            policy.theta += theta_sign * alpha_theta * delta * z_theta
            if decay:
                I *= GAMMA
    return policy.theta.copy(), w


def check_replay(result, env, n_episodes, name, mistakes, lambdas=None):
    """The result of a box on the chain equals the hand replay; if not, name the mistake it matches."""
    theta, w = replay_chain(env.actions, n_episodes, lambdas)
    wrong = {mistake: np.concatenate(replay_chain(env.actions, n_episodes, lambdas, **change))
             for mistake, change in mistakes.items()}
    got = np.concatenate([np.asarray(result.theta, dtype=float), np.asarray(result.w, dtype=float)])
    assert close(got, np.concatenate([theta, w])), (
        f"{name} on the chain s0 -> s1 -> terminal ({n_episodes} episodes, actions {env.actions}, rewards 1 + action, "
        f"gamma = {GAMMA}, alpha_theta = {ALPHA_THETA}, alpha_w = {ALPHA_W}"
        f"{f', lambdas = {lambdas}' if lambdas else ''}"
        f", w starting at {W0.tolist()} where w[2] is the terminal state's) ended with theta = "
        f"{np.round(result.theta, 6).tolist()} and w = {np.round(result.w, 6).tolist()}; the box, step by step, gives "
        f"theta = {np.round(theta, 6).tolist()} and w = {np.round(w, 6).tolist()} (tolerance 1e-12)."
        f"{diagnosis(got, wrong)}")
    assert result.episode_returns.tolist() == [2.0 + sum(env.actions[2 * k: 2 * k + 2]) for k in range(n_episodes)], (
        f"episode_returns must be each episode's sum of rewards; got {result.episode_returns.tolist()}")
    assert result.episode_lengths.tolist() == [2] * n_episodes and result.episode_terminated.all(), (
        "every episode of the chain lasts 2 steps and terminates (episode_lengths, episode_terminated)")


def test_one_step_actor_critic_follows_the_box_step_by_step(impl):
    """Two episodes on the chain, replayed by hand: delta, then w, then theta with I = gamma^t, after every step.

    delta = R + gamma v(S', w) - v(S, w) with v(terminal) = 0, computed once before w moves;
    w += alpha_w delta grad v(S, w); theta += alpha_theta I delta grad ln pi(A | S, theta); I
    starts at 1 in each episode and is multiplied by gamma after each step. Exact up to float
    rounding (1e-12).
    """
    env = RecordAll(two_step_chain().to_env())
    policy = SoftmaxLinearPolicy(shared_features(), theta=THETA0)
    result = impl.one_step_actor_critic(env, policy, LinearValue(tabular_state_features(3), w=W0),
                                        ALPHA_THETA, ALPHA_W, GAMMA, 2, seed=3)
    check_replay(result, env, 2, "one_step_actor_critic", ONE_STEP_MISTAKES)
    assert result.policy is policy and close(policy.theta, result.theta), (
        "train the policy passed in, in place (policy.theta += ...), and return it with a copy of its final theta")


TRACE_MISTAKES = {
    **ONE_STEP_MISTAKES,
    "the traces are not reset to 0 at the start of each episode": {"reset_traces": False},
    "z_theta accumulates grad ln pi without the factor I": {"I_in_trace": False},
    "the traces decay by lambda alone (the box decays them by gamma lambda)": {"gamma_in_trace": False},
    "lambda_theta and lambda_w are swapped": {"swap_lambdas": True},
}


def test_actor_critic_traces_follow_the_box_step_by_step(impl):
    """Two episodes on the chain with lambda_theta = 0.5, lambda_w = 0.8, replayed by hand.

    z_w <- gamma lambda_w z_w + grad v(S, w); z_theta <- gamma lambda_theta z_theta + I grad ln
    pi(A | S, theta); w += alpha_w delta z_w; theta += alpha_theta delta z_theta; the traces start
    at 0 in every episode. Exact up to float rounding (1e-12).
    """
    env = RecordAll(two_step_chain().to_env())
    policy = SoftmaxLinearPolicy(shared_features(), theta=THETA0)
    result = impl.actor_critic_traces(env, policy, LinearValue(tabular_state_features(3), w=W0),
                                      ALPHA_THETA, ALPHA_W, 0.5, 0.8, GAMMA, 2, seed=3)
    check_replay(result, env, 2, "actor_critic_traces", TRACE_MISTAKES, lambdas=(0.5, 0.8))


# ---------------------------------------------------------------- lambda = 0, episode ends, one-step episodes
def target_env(c: float = 2.0):
    """One state; the action a (a Box of shape (1,)) pays -(a - c)^2 and ends the episode."""

    class Target(gym.Env):
        observation_space = gym.spaces.Discrete(1)
        action_space = gym.spaces.Box(-np.inf, np.inf, (1,))

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return 0, {}

        def step(self, action):
            return 0, -float((action[0] - c) ** 2), True, False, {}

    return Target()


@pytest.mark.parametrize("problem", ["short corridor", "gaussian target"])
def test_lambdas_zero_reproduce_the_one_step_box_bit_for_bit(impl, problem):
    """With lambda_theta = lambda_w = 0 the traces hold only the last step's gradients: the one-step box, same bits.

    z <- 0 * z + I grad is I grad exactly, and the same seed draws the same actions, so theta, w
    and every return must agree to the last bit (compare with ==, not a tolerance).
    """
    def run(name):
        if problem == "short corridor":
            env = short_corridor().to_env(max_episode_steps=200)
            policy, value = SoftmaxLinearPolicy(short_corridor_features(), theta=THETA_LEFT), \
                LinearValue(tabular_state_features(4))
        else:
            env, policy, value = target_env(), GaussianLinearPolicy(bias_features()), LinearValue(bias_features())
        result = run_box(impl, name, env, policy, value, 2**-4, 2**-3, 0.9, 40, lambdas=(0.0, 0.0), seed=5)
        return [result.theta, result.w, result.episode_returns, result.episode_lengths]

    for one, traces, what in zip(run("one_step_actor_critic"), run("actor_critic_traces"),
                                 ["theta", "w", "episode_returns", "episode_lengths"]):
        assert_equal(traces, one, err_msg=(
            f"{problem}: actor_critic_traces with both lambdas 0 must give the {what} of one_step_actor_critic bit for "
            "bit; group the actor's update as (alpha_theta delta) (I grad ln pi) in both, and draw the same random "
            "numbers in the same order"))


def one_state_env(terminates: bool) -> gym.Env:
    """State 0 pays 1 per step; it either terminates (into state 1) or stays in state 0 and is cut after 1 step."""
    if terminates:
        return TabularMDP([[[(1.0, 1, 1.0, True)]], [[(1.0, 1, 0.0, True)]]], initial=[1.0, 0.0]).to_env()
    return TabularMDP([[[(1.0, 0, 1.0, False)]], [[(1.0, 1, 0.0, True)]]], initial=[1.0, 0.0]).to_env(
        max_episode_steps=1)


@pytest.mark.parametrize("name", ALGORITHMS)
@pytest.mark.parametrize("terminates", [True, False], ids=["terminated", "truncated"])
def test_termination_does_not_bootstrap_and_truncation_does(impl, name, terminates):
    """One step from state 0, with v(0) = 2, gamma = 0.5, alpha_w = 0.25, reward 1.

    Terminated (a terminal state, v = 0): delta = 1 - 2 = -1, so w[0] = 2 - 0.25 = 1.75.
    Truncated by a time limit (S' = 0 is not terminal): delta = 1 + 0.5 * 2 - 2 = 0, w[0] stays 2.
    """
    value = LinearValue(tabular_state_features(2), w=[2.0, 0.0])
    policy = SoftmaxLinearPolicy(tabular_features(2, 1))  # one action
    result = run_box(impl, name, one_state_env(terminates), policy, value, 0.1, 0.25, 0.5, 1, seed=0)
    expected = 1.75 if terminates else 2.0
    rule = ("a terminated step's v(S') is 0: delta = R - v(S)" if terminates else
            "a truncated step (a time limit, not a terminal state) bootstraps: delta = R + gamma v(S') - v(S)")
    assert result.w[0] == expected, f"{name}: {rule}, so w[0] must be {expected}, got {result.w[0]}"
    assert result.episode_terminated.tolist() == [terminates], (
        f"episode_terminated must be [{terminates}] ({'terminated' if terminates else 'cut by the time limit'})")


def test_on_one_step_episodes_the_actor_critic_is_reinforce_with_baseline(impl):
    """With one step per episode, G = R = the one-step target and I = 1: both boxes make the same updates.

    So one-step actor-critic, the traces version and REINFORCE with baseline (sutton.pg), run
    with the same seed on the Gaussian target problem, must end with the same bits.
    """
    def run(name):
        policy, value = GaussianLinearPolicy(bias_features()), LinearValue(bias_features())
        if name == "reinforce_with_baseline":
            return reinforce_with_baseline(target_env(), policy, value, 0.01, 0.1, 1.0, 50, seed=4).theta
        return run_box(impl, name, target_env(), policy, value, 0.01, 0.1, 1.0, 50, seed=4).theta

    reference = run("reinforce_with_baseline")
    for name in ALGORITHMS:
        assert_equal(run(name), reference, err_msg=(
            f"{name} on one-step episodes must equal reinforce_with_baseline bit for bit (delta = R - v(S) and I = 1)"))


# ---------------------------------------------------------------- the short corridor (Example 13.1)
@pytest.mark.slow
@pytest.mark.parametrize("name", ALGORITHMS)
def test_actor_critic_on_the_short_corridor_approaches_the_optimum(impl, name):
    """From pi(right) = 0.05, 1000 episodes bring J(p) = v_pi(s0) close to the optimum v* = -11.6.

    8 runs (seeds 0-7), actor on the book's features (one p for all cells), tabular critic,
    alpha_theta = 2^-6, alpha_w = 2^-4, gamma = 1 (lambdas 0.5 for the traces box). The check
    is on the exact value J(p) of each final policy: its mean over the runs must be within
    0.5 of v* (measured: within 0.2, with a standard error over runs of about 0.05; 0.5 is
    v* minus J at p = 0.33 or 0.79, policies clearly still learning). A box that learns the
    wrong way ends near p = 0.05 (J = -82) or p = 0.95 (J = -42).
    """
    values = []
    for seed in range(8):
        policy = SoftmaxLinearPolicy(short_corridor_features(), theta=THETA_LEFT)
        env = short_corridor().to_env(max_episode_steps=1000)
        run_box(impl, name, env, policy, LinearValue(tabular_state_features(4)), 2**-6, 2**-4, 1.0, 1000, seed=seed)
        values.append(short_corridor_value(float(policy.probs(0)[1])))
    mean = float(np.mean(values))
    assert abs(mean - V_STAR) < 0.5, (
        f"{name} on the short corridor: after 1000 episodes the mean J(p) over 8 runs is {mean:.2f}, not within 0.5 "
        f"of v* = {V_STAR:.2f} (final J per run: {np.round(values, 1).tolist()})")


# ---------------------------------------------------------------- determinism and records
@pytest.mark.parametrize("name", ALGORITHMS)
def test_same_seed_gives_the_same_bits(impl, name):
    """Every random choice flows from one generator seeded by ``seed``: two runs are identical."""
    def run():
        policy = SoftmaxLinearPolicy(short_corridor_features(), theta=THETA_LEFT)
        env = short_corridor().to_env(max_episode_steps=300)
        r = run_box(impl, name, env, policy, LinearValue(tabular_state_features(4)), 2**-6, 2**-4, 1.0, 20, seed=7)
        return [r.theta, r.w, r.episode_returns, r.episode_lengths]

    for a, b in zip(run(), run()):
        assert_equal(a, b, err_msg=("two runs with seed 7 differ: draw every random number from the run's one "
                                    "generator (ActorCriticRun's rng), no global random state"))


@pytest.mark.parametrize("name", ALGORITHMS)
def test_theta_history_holds_theta_before_every_episode_and_at_the_end(impl, name):
    """record_history=True: theta_history[k] is theta before episode k, and the last row the final theta."""
    env = short_corridor().to_env(max_episode_steps=300)
    policy = SoftmaxLinearPolicy(short_corridor_features(), theta=THETA_LEFT)
    r = run_box(impl, name, env, policy, LinearValue(tabular_state_features(4)), 2**-6, 2**-4, 1.0, 3, seed=1,
                record_history=True)
    assert r.theta_history.shape == (4, 2), f"theta_history must have shape (n_episodes + 1, 2), got " \
                                            f"{None if r.theta_history is None else r.theta_history.shape}"
    assert_equal(r.theta_history[0], THETA_LEFT, err_msg="theta_history[0] must be theta before the first episode")
    assert_equal(r.theta_history[-1], r.theta, err_msg="theta_history[-1] must be the final theta")
    assert r.value is not None and close(r.value.w, r.w), "the result holds the critic (value) and a copy of its w"


# ---------------------------------------------------------------- bad arguments
BAD_ARGUMENTS = {
    "alpha_theta 0": ({"alpha_theta": 0.0}, "alpha_theta"), "alpha_w NaN": ({"alpha_w": float("nan")}, "alpha_w"),
    "gamma 1.5": ({"gamma": 1.5}, "gamma"), "n_episodes 0": ({"n_episodes": 0}, "n_episodes"),
    "lambda_theta -0.1": ({"lambdas": (-0.1, 0.5)}, "lambda_theta"),
    "lambda_w 1.5": ({"lambdas": (0.5, 1.5)}, "lambda_w"),
}
BAD_CASES = [(name, case) for name in ALGORITHMS for case in BAD_ARGUMENTS
             if name == "actor_critic_traces" or "lambda" not in case]  # the one-step box has no lambdas


@pytest.mark.parametrize("name, case", BAD_CASES, ids=[f"{name}: {case}" for name, case in BAD_CASES])
def test_bad_step_sizes_discounts_lambdas_and_counts_are_refused_by_name(impl, name, case):
    """A ValueError naming the argument, before any work (sutton.checks' helpers raise exactly these)."""
    change, word = BAD_ARGUMENTS[case]
    args = {"alpha_theta": 0.1, "alpha_w": 0.1, "gamma": 1.0, "n_episodes": 5, "lambdas": (0.5, 0.5), **change}
    policy = SoftmaxLinearPolicy(short_corridor_features())
    with pytest.raises(ValueError, match=word):
        run_box(impl, name, short_corridor().to_env(), policy, LinearValue(bias_features()), args["alpha_theta"],
                args["alpha_w"], args["gamma"], args["n_episodes"], lambdas=args["lambdas"])


@pytest.mark.parametrize("name", ALGORITHMS)
def test_a_diverging_critic_stops_with_a_floating_point_error_naming_the_step_size(impl, name):
    """With alpha_w = 1e308, w overflows at once: a FloatingPointError saying to try a smaller alpha_w.

    (sutton.checks.check_finite(w, "w", episode, "alpha_w", alpha_w) after each episode says exactly this.)
    """
    policy = SoftmaxLinearPolicy(short_corridor_features(), theta=THETA_LEFT)
    env = short_corridor().to_env(max_episode_steps=100)
    with pytest.raises(FloatingPointError, match="smaller alpha_w"), np.errstate(over="ignore", invalid="ignore"):
        run_box(impl, name, env, policy, LinearValue(tabular_state_features(4)), 0.1, 1e308, 1.0, 5, seed=0)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_envs_policies_and_critics_that_do_not_fit_are_refused(impl, name):
    """A critic without w/value/grad, a softmax policy on Box actions, a Gaussian one of the wrong size: errors."""
    policy = SoftmaxLinearPolicy(short_corridor_features())
    with pytest.raises(TypeError, match="critic"):
        run_box(impl, name, short_corridor().to_env(), policy, object(), 0.1, 0.1, 1.0, 5)
    with pytest.raises(TypeError, match="Discrete action space"):
        run_box(impl, name, gym.make("Pendulum-v1"), policy, LinearValue(bias_features()), 0.1, 0.1, 1.0, 5)
    with pytest.raises(ValueError, match="shape"):
        run_box(impl, name, gym.make("Pendulum-v1"), GaussianLinearPolicy(state_features(3), action_dim=2),
                LinearValue(state_features(3)), 0.1, 0.1, 1.0, 5)
    with pytest.raises(TypeError, match="Gaussian"):
        run_box(impl, name, short_corridor().to_env(), GaussianLinearPolicy(bias_features()),
                LinearValue(bias_features()), 0.1, 0.1, 1.0, 5)


@pytest.mark.time_limit(30, "an episode without a time limit must stop with sutton.envs.EndlessEpisodeError after "
                            "sutton.envs.MAX_EPISODE_STEPS steps (ActorCriticRun.step does this: step with run.step)")
@pytest.mark.parametrize("name", ALGORITHMS)
def test_an_endless_episode_raises_instead_of_hanging(impl, name, monkeypatch):
    """A policy that never reaches the goal, in an env without a time limit, stops with EndlessEpisodeError.

    From the first cell, "left" stays there, and pi(right) = e^-100 is never drawn. The step
    limit is lowered to 50 for the test (sutton.envs.MAX_EPISODE_STEPS, read at every step).
    """
    import sutton.envs
    from sutton.envs import EndlessEpisodeError

    monkeypatch.setattr(sutton.envs, "MAX_EPISODE_STEPS", 50)
    policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[50.0, -50.0])  # always left
    with pytest.raises(EndlessEpisodeError, match="50 steps"):
        run_box(impl, name, short_corridor().to_env(), policy, LinearValue(bias_features()), 1e-9, 1e-9, 1.0, 3,
                seed=0)


# ---------------------------------------------------------------- the Gaussian policy (§13.7)
GAUSSIAN_CASES = {
    "constant std, 1-d action": (lambda: GaussianLinearPolicy(state_features(2), theta=[0.3, -0.7, 0.2, -0.4]),
                                 np.array([0.5, -1.0]), np.array([0.9])),
    "state-dependent std": (lambda: GaussianLinearPolicy(state_features(2), state_features(2),
                                                         theta=[0.3, -0.7, 0.2, 0.1, 0.2, -0.5]),
                            np.array([0.5, -1.0]), np.array([-0.4])),
    "2-d action": (lambda: GaussianLinearPolicy(state_features(2), state_features(2), action_dim=2,
                                                theta=np.linspace(-0.6, 0.5, 12)),
                   np.array([0.5, -1.0]), np.array([0.3, -1.2])),
}


@pytest.mark.parametrize("case", GAUSSIAN_CASES, ids=list(GAUSSIAN_CASES))
def test_gaussian_log_prob_is_the_normal_density_and_its_gradient_the_central_difference(case):
    """ln pi(a | s) is the sum of the components' normal log-densities (statistics.NormalDist), and
    grad_log_prob (Exercise 13.4: (a - mu) / sigma^2 x_mu and ((a - mu)^2 / sigma^2 - 1) x_sigma)
    equals its central difference (within 1e-6 relative, the round-off of eps = 1e-6).
    """
    make, s, a = GAUSSIAN_CASES[case]
    policy = make()
    expected = sum(math.log(NormalDist(m, sd).pdf(x)) for m, sd, x in zip(policy.mean(s), policy.std(s), a))
    assert_close(policy.log_prob(s, a), expected, rtol=1e-12, err_msg="log_prob must be the normal log-density")

    def log_prob(theta):
        return GaussianLinearPolicy(policy.mean_features, policy.std_features, theta=theta,
                                    action_dim=policy.action_dim).log_prob(s, a)

    assert_close(policy.grad_log_prob(s, a), central_difference(log_prob, policy.theta), rtol=1e-6, atol=1e-8,
                 err_msg="grad_log_prob must equal the central difference of log_prob")


def test_gaussian_policy_is_stable_for_large_parameters():
    """A log-std of +-1000 is clipped to LOG_STD_BOUNDS: std, samples and eligibility stay finite.

    Where the clip is active the policy's std does not depend on theta_sigma, so that part of the
    gradient is exactly 0 (and the central difference agrees); the mean part is (a - mu) / sigma^2.
    """
    rng = np.random.default_rng(0)
    for log_std, bound in [(1000.0, LOG_STD_BOUNDS[1]), (-1000.0, LOG_STD_BOUNDS[0])]:
        policy = GaussianLinearPolicy(bias_features(), theta=[1e6, log_std])
        with np.errstate(all="raise"):
            sigma = policy.std(0)
            a = policy.sample(0, rng)
            grad = policy.grad_log_prob(0, a)
        assert_close(sigma, [math.exp(bound)], rtol=1e-12, err_msg=f"a log-std of {log_std} must be clipped to {bound}")
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(grad)), f"log-std {log_std}: a = {a}, grad = {grad}"
        assert grad[1] == 0.0, f"the clipped log-std has no gradient, got {grad[1]}"
        assert_close(grad[0], (a[0] - 1e6) / sigma[0] ** 2, rtol=1e-9, err_msg="the mean part is (a - mu) / sigma^2")


def test_gaussian_policy_refuses_what_does_not_fit():
    with pytest.raises(TypeError, match="state features"):
        GaussianLinearPolicy(short_corridor_features())
    with pytest.raises(ValueError, match="shape"):
        GaussianLinearPolicy(bias_features(), theta=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="different observations"):
        GaussianLinearPolicy(state_features(2), state_features(3))
    with pytest.raises(ValueError, match="shape"):
        GaussianLinearPolicy(bias_features(), action_dim=1).grad_log_prob(0, np.zeros(2))


def closed_form_gradient(mu: float, sigma: float, c: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of one episode's estimate (R - b) grad ln pi(A), A ~ N(mu, sigma^2), R = -(A - c)^2.

    Write A = mu + sigma e with e ~ N(0, 1) and d = mu - c, so that -R = (d + sigma e)^2. The
    eligibility is (e / sigma, e^2 - 1) for (theta_mu = mu, theta_sigma = ln sigma). With
    q = -(R - b) = P + Q e + S e^2, P = d^2 + b, Q = 2 d sigma, S = sigma^2, and the normal
    moments E e^2 = 1, E e^4 = 3, E e^6 = 15, E e^8 = 105 (odd ones 0):

    * means: E[-q e / sigma] = -(Q + 0) / sigma = -2d, E[-q (e^2 - 1)] = -2 S = -2 sigma^2: the
      gradient of J = E R = -(d^2 + sigma^2) in (mu, ln sigma), whatever the baseline b;
    * second moments: E[q^2 e^2] / sigma^2 = (P^2 + 3 Q^2 + 15 S^2 + 6 P S) / sigma^2 and
      E[q^2 (e^2 - 1)^2] = 2 P^2 + 10 Q^2 + 78 S^2 + 20 P S.
    """
    d = mu - c
    P, Q, S = d * d + b, 2 * d * sigma, sigma * sigma
    mean = np.array([-2 * d, -2 * S])
    second = np.array([(P * P + 3 * Q * Q + 15 * S * S + 6 * P * S) / S,
                       2 * P * P + 10 * Q * Q + 78 * S * S + 20 * P * S])
    return mean, np.sqrt(second - mean**2)


@pytest.mark.parametrize("b", [0.0, -2.0], ids=["no baseline", "baseline -2"])
def test_the_expected_gradient_of_a_gaussian_policy_is_the_closed_form(b):
    """The mean of 4000 one-episode estimates (sutton.pg: generate_episode, policy_gradient_estimate) is grad J.

    mu = 0.5, sigma = 0.8, c = 2: grad J = (-2 (mu - c), -2 sigma^2) = (3, -1.28) (derivation in
    closed_form_gradient). Tolerance: 4 standard errors of the mean, from the closed-form
    standard deviation of one estimate over sqrt(4000).
    """
    mu, sigma, c, n = 0.5, 0.8, 2.0, 4000
    policy = GaussianLinearPolicy(bias_features(), theta=[mu, math.log(sigma)])
    value = LinearValue(bias_features(), w=[b])
    env, rng = target_env(c), np.random.default_rng(11)
    estimates = np.array([policy_gradient_estimate(policy, generate_episode(env, policy, rng, seed=k), 1.0,
                                                   value=value) for k in range(n)])
    mean, sd = closed_form_gradient(mu, sigma, c, b)
    error, tolerance = estimates.mean(axis=0) - mean, 4 * sd / math.sqrt(n)
    assert np.all(np.abs(error) < tolerance), (
        f"the mean policy-gradient estimate {estimates.mean(axis=0).round(3)} is not within 4 standard errors "
        f"{tolerance.round(3)} of the closed form {mean}")


@pytest.mark.parametrize("name", ["reinforce", "reinforce_with_baseline", *ALGORITHMS])
def test_every_policy_gradient_algorithm_moves_the_gaussian_mean_to_c(impl, name):
    """On the target problem (reward -(a - c)^2, c = 2), 2000 episodes from mu = 0, sigma = 1 end with mu near c.

    alpha_theta = 0.01, alpha_w = 0.1 (the critic's lambdas 0.5). Measured over seeds 0-9: the
    final mu has a spread (standard deviation) of 0.02 around c and sigma shrinks to about 0.1;
    the tolerance 0.1 is five of those standard deviations.
    """
    policy, value = GaussianLinearPolicy(bias_features()), LinearValue(bias_features())
    env = target_env(2.0)
    if name == "reinforce":
        reinforce(env, policy, 0.01, 1.0, 2000, seed=0)
    elif name == "reinforce_with_baseline":
        reinforce_with_baseline(env, policy, value, 0.01, 0.1, 1.0, 2000, seed=0)
    else:
        run_box(impl, name, env, policy, value, 0.01, 0.1, 1.0, 2000, seed=0)
    mu, sigma = policy.mean(0)[0], policy.std(0)[0]
    assert abs(mu - 2.0) < 0.1 and sigma < 0.5, (
        f"{name} with a Gaussian policy ended with mu = {mu:.3f}, sigma = {sigma:.3f}; the best action is c = 2 "
        "(the gradient of J = -((mu - c)^2 + sigma^2) points there and shrinks sigma)")


# ---------------------------------------------------------------- the features cache of the approximators
def test_remembered_features_give_the_same_bits_as_recomputing_them(monkeypatch):
    """The approximators reuse the features of their last two states: a run must not change by a bit without it.

    One-step actor-critic on CartPole-v1 (linear actor and critic) and a Gaussian actor-critic,
    once as the package runs them and once with the cache bypassed (every call recomputes).
    """
    import sutton.actor_critic
    import sutton.approximation
    from sutton.actor_critic import one_step_actor_critic

    monkeypatch.setattr(sutton.actor_critic, "_polynomial_fast_path", lambda policy, value: False)  # the box itself

    def run():
        cart = one_step_actor_critic(gym.make("CartPole-v1"), SoftmaxLinearPolicy(per_action_features(4, 2)),
                                     LinearValue(state_features(4)), 0.01, 0.05, 0.99, 20, seed=3)
        gauss = one_step_actor_critic(target_env(), GaussianLinearPolicy(bias_features()), LinearValue(bias_features()),
                                      0.01, 0.1, 1.0, 20, seed=3)
        return [cart.theta, cart.w, cart.episode_lengths, gauss.theta, gauss.w]

    cached = run()
    monkeypatch.setattr(sutton.approximation._LastFeatures, "__call__", lambda self, s: self.features(s))
    for a, b in zip(cached, run()):
        assert_equal(a, b, err_msg="remembering the last features changed the results")


def test_remembered_features_follow_an_observation_changed_in_place():
    """A state is recognised by its value: an env that updates one observation array in place is not fooled."""
    value = LinearValue(state_features(2), w=[1.0, 2.0, 0.5])
    s = np.array([1.0, 1.0])
    assert value.value(s) == 3.5
    s[0] = 3.0  # the same array, another state
    assert value.value(s) == 5.5, "the features of a changed observation must be recomputed"
    assert not value.grad(s).flags.writeable, "the remembered features are read-only, so no caller can change them"


def test_gaussian_policy_save_and_load_round_trip_is_exact(tmp_path):
    """theta, action_dim and the features' names go to an .npz without pickle and come back bit for bit."""
    policy = GaussianLinearPolicy(state_features(2), state_features(2), theta=np.linspace(-1, 1, 12), action_dim=2)
    loaded = GaussianLinearPolicy.load(policy.save(tmp_path / "gauss"), state_features(2), state_features(2))
    assert_equal(loaded.theta, policy.theta, err_msg="the loaded theta differs")
    assert loaded.action_dim == 2
    with pytest.raises(ValueError, match="features"):
        GaussianLinearPolicy.load(tmp_path / "gauss.npz", state_features(2))  # saved with state std features


# ---------------------------------------------------------------- the one-step box's private fast path
#: (env, obs_dim, n_actions, the features' layout): a time limit that cuts episodes, squares, three actions.
FAST_PATH_CASES = {
    "CartPole-v1, x = [s, 1]": (lambda: gym.make("CartPole-v1"), 4, 2, {}),
    "CartPole-v1 cut at 25 steps, x = [s, s^2]": (lambda: gym.make("CartPole-v1", max_episode_steps=25), 4, 2,
                                                  {"quadratic": True, "bias": False}),
    "MountainCar-v0 (3 actions) cut at 40 steps, x = [s, s^2, 1]": (
        lambda: gym.make("MountainCar-v0", max_episode_steps=40), 2, 3, {"quadratic": True}),
}


@pytest.mark.parametrize("seed_kind", ["int seed", "generator"])
@pytest.mark.parametrize("case", FAST_PATH_CASES)
def test_the_fast_path_of_the_one_step_box_gives_its_bits(case, seed_kind, monkeypatch):
    """one_step_actor_critic has a private fast path for per_action_ and state_features: the box, bit for bit.

    Each case runs twice from the same seed, once as the package runs it (the fast path) and
    once with the fast path switched off (the box's own lines); theta, w, theta before every
    episode, every return, length and ending must agree to the last bit, and so must the next
    number of a generator passed as the seed (the fast path draws its uniforms in blocks only
    from a generator of its own).
    """
    import sutton.actor_critic as ac

    make_env, obs_dim, n_actions, layout = FAST_PATH_CASES[case]

    def run():
        actor, critic = per_action_features(obs_dim, n_actions, **layout), state_features(obs_dim, **layout)
        policy = SoftmaxLinearPolicy(actor, theta=np.linspace(-0.5, 0.5, actor.n_features))
        value = LinearValue(critic, w=np.full(critic.n_features, 0.25))
        seed = np.random.default_rng(11) if seed_kind == "generator" else 11
        result = ac.one_step_actor_critic(make_env(), policy, value, 0.05, 0.1, 0.99, 30, seed=seed,
                                          record_history=True)
        return {"theta": result.theta, "w": result.w, "theta_history": result.theta_history,
                "episode_returns": result.episode_returns, "episode_lengths": result.episode_lengths,
                "episode_terminated": result.episode_terminated,
                "the generator's next number": seed.random() if seed_kind == "generator" else 0.0}

    policy = SoftmaxLinearPolicy(per_action_features(obs_dim, n_actions, **layout))
    assert ac._polynomial_fast_path(policy, LinearValue(state_features(obs_dim, **layout))), "the case must take it"
    fast = run()
    monkeypatch.setattr(ac, "_polynomial_fast_path", lambda policy, value: False)
    box = run()
    assert "cut" not in case or not box["episode_terminated"].all(), "the time limit must cut some episodes"
    for what in fast:
        assert_equal(fast[what], box[what], err_msg=f"{case}, {seed_kind}: the fast path changed {what}")


#: How a run stops early: (the env, the step sizes, sutton.envs.MAX_EPISODE_STEPS, the error, its message).
FAST_PATH_STOPS = {
    "a diverging critic": (lambda: gym.make("CartPole-v1"), (0.05, 1e308), None, FloatingPointError, "smaller alpha_w"),
    "an endless episode": (lambda: gym.envs.classic_control.CartPoleEnv(), (0.05, 0.1), 5, EndlessEpisodeError,
                           "5 steps"),
}


@pytest.mark.parametrize("stop", FAST_PATH_STOPS)
def test_the_fast_path_stops_as_the_box_does(stop, monkeypatch):
    """The fast path raises the box's error, with theta and w as the box leaves them at that step.

    The fast path updates its own copy of theta and w and does run.step's bookkeeping inline:
    a FloatingPointError after the first episode (alpha_w = 1e308) and an EndlessEpisodeError
    at step 5 of an env without a time limit (MAX_EPISODE_STEPS lowered to 5; CartPole's first
    episode is longer) must come with the same message, and theta and w must hold the box's
    numbers to the bit (NaN ones included). theta starts at 0: the first preferences tie.
    """
    import sutton.actor_critic as ac
    import sutton.envs

    make_env, (alpha_theta, alpha_w), max_steps, error, message = FAST_PATH_STOPS[stop]
    if max_steps is not None:
        monkeypatch.setattr(sutton.envs, "MAX_EPISODE_STEPS", max_steps)

    def run():
        policy, value = SoftmaxLinearPolicy(per_action_features(4, 2)), LinearValue(state_features(4))
        with pytest.raises(error, match=message) as raised, np.errstate(over="ignore", invalid="ignore"):
            ac.one_step_actor_critic(make_env(), policy, value, alpha_theta, alpha_w, 0.99, 3, seed=5)
        return str(raised.value), policy.theta.copy(), value.w.copy()

    fast = run()
    monkeypatch.setattr(ac, "_polynomial_fast_path", lambda policy, value: False)
    box = run()
    assert fast[0] == box[0], f"{stop}: the fast path's message differs from the box's"
    assert np.all(box[1] != 0.0), f"{stop}: the case must update every entry of theta before it stops"
    for what, ours, theirs in zip(("theta", "w"), fast[1:], box[1:]):  # bytes: NaN's bits too
        assert ours.tobytes() == theirs.tobytes(), f"{stop}: the fast path left {what} = {ours}, the box {theirs}"


def test_the_fast_path_is_taken_only_for_the_maps_it_rebuilds():
    """The fast path rebuilds per_action_features and state_features of one layout; anything else runs the box."""
    from sutton.actor_critic import _polynomial_fast_path

    class MyPolicy(SoftmaxLinearPolicy):
        pass

    assert _polynomial_fast_path(SoftmaxLinearPolicy(per_action_features(4, 2)), LinearValue(state_features(4)))
    refused = {
        "a critic without the bias": (SoftmaxLinearPolicy(per_action_features(4, 2)),
                                      LinearValue(state_features(4, bias=False))),
        "a critic with squares the actor lacks": (SoftmaxLinearPolicy(per_action_features(4, 2)),
                                                  LinearValue(state_features(4, quadratic=True))),
        "the seed's general features": (SoftmaxLinearPolicy(general_features(4, 2)), LinearValue(state_features(4))),
        "a subclass of the policy (it may change a method)": (MyPolicy(per_action_features(4, 2)),
                                                              LinearValue(state_features(4))),
        "more than 64 parameters": (SoftmaxLinearPolicy(per_action_features(40, 2)), LinearValue(state_features(40))),
        "one feature per block (numpy's dot multiplies it itself)": (
            SoftmaxLinearPolicy(per_action_features(1, 2, bias=False)), LinearValue(state_features(1, bias=False))),
    }
    for why, (policy, value) in refused.items():
        assert not _polynomial_fast_path(policy, value), f"the fast path must not be taken for {why}"


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("layout", [{}, {"quadratic": True}, {"quadratic": True, "bias": False}], ids=str)
def test_the_fast_paths_features_are_the_maps(layout, dtype):
    """_BlockFeatures writes x(s, .) and x(s) as per_action_features and state_features compute them.

    The critic's x(s) bit for bit; X equal in value (the map's einsum turns a state's -0.0
    into +0.0 in X, the copy keeps it: the fast path's docstring shows no preference changes).
    """
    from sutton.actor_critic import _BlockFeatures

    buffer = _BlockFeatures(3, 3, layout.get("quadratic", False), layout.get("bias", True))
    for s in (np.array([0.5, -1.25, 3.0], dtype=dtype), np.array([-0.0, 1e-30, -7.5], dtype=dtype)):
        x = buffer.set(s)
        assert buffer.X.tobytes() == per_action_features(3, 3, **layout)(s).tobytes() or -0.0 in s.tolist()
        assert_equal(buffer.X, per_action_features(3, 3, **layout)(s), err_msg=f"x(s, .) of {s} ({layout})")
        assert buffer.x.tobytes() == state_features(3, **layout)(s).tobytes(), f"x(s) of {s} ({layout})"
        assert x == state_features(3, **layout)(s).tolist()
