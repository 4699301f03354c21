"""Tests of sutton.dqn: replay memory, targets, DQN against value iteration, determinism, CartPole.

Run them on your own module with ``pytest tests/test_dqn.py --impl my_dqn.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sutton.dp import q_from_v, value_iteration
from sutton.mdp import TabularMDP


# ---------------------------------------------------------------------------- models
def chain_mdp(n: int = 5, slip: float = 0.1) -> TabularMDP:
    """A corridor of ``n`` cells: left/right moves (slipping the other way with prob ``slip``); +1 at the right end.

    The rightmost cell is terminal; every other step earns 0, so Q*(s, right) = gamma^(steps to go)
    up to the slips.
    """
    goal = n - 1

    def move(s: int, step: int) -> tuple[int, float, bool]:
        s2 = min(max(s + step, 0), goal)
        return s2, float(s2 == goal), s2 == goal

    transitions = []
    for s in range(n):
        if s == goal:
            transitions.append([[(1.0, s, 0.0, True)], [(1.0, s, 0.0, True)]])
            continue
        actions = []
        for step in (-1, +1):
            intended, other = move(s, step), move(s, -step)
            actions.append([(1.0 - slip, *intended), (slip, *other)])
        transitions.append(actions)
    return TabularMDP(transitions, name=f"chain{n}")


def one_hot_env(mdp: TabularMDP, max_episode_steps: int) -> gym.Env:
    """The MDP as a gymnasium env with one-hot Box observations (what DQN needs)."""
    return gym.wrappers.FlattenObservation(mdp.to_env(max_episode_steps=max_episode_steps))


# ---------------------------------------------------------------------------- replay memory
def test_replay_ring_overwrites_the_oldest(impl):
    """After capacity + k additions the buffer holds exactly the last `capacity` transitions."""
    D = impl.ReplayBuffer(10, (2,), seed=0)
    for t in range(13):
        D.add([t, -t], t % 3, float(t), [t + 1, -t - 1], t == 12)
    assert len(D) == 10
    assert sorted(D.observations[:, 0].tolist()) == list(range(3, 13))
    # Every row still holds one consistent transition.
    np.testing.assert_array_equal(D.next_observations[:, 0], D.observations[:, 0] + 1)
    np.testing.assert_array_equal(D.rewards, D.observations[:, 0])
    np.testing.assert_array_equal(D.actions, D.observations[:, 0].astype(int) % 3)
    assert D.terminated.sum() == 1 and D.terminated[D.observations[:, 0] == 12] == 1


def test_replay_sampling_is_uniform(impl):
    """Sampled indices are uniform over the stored transitions (chi-square goodness of fit).

    100,000 draws over 10 transitions: under uniformity the chi-square statistic has 9 degrees
    of freedom; its 0.999 quantile is 27.88, so a correct sampler fails with probability 0.001
    (and never with this fixed seed).
    """
    D = impl.ReplayBuffer(10, (1,), seed=1)
    for t in range(10):
        D.add([t], 0, 0.0, [t], False)
    counts = np.zeros(10)
    for _ in range(1000):
        obs, *_ = D.sample(100)
        counts += np.bincount(obs[:, 0].astype(int), minlength=10)
    expected = counts.sum() / 10
    assert ((counts - expected) ** 2 / expected).sum() < 27.88


def test_replay_samples_only_stored_transitions(impl):
    """Before the ring is full, samples come only from the rows written so far."""
    D = impl.ReplayBuffer(100, (1,), seed=0)
    for t in range(3):
        D.add([t + 1], 0, 0.0, [0], False)
    obs, *_ = D.sample(1000)
    assert set(obs[:, 0].tolist()) == {1.0, 2.0, 3.0}


def test_replay_sampling_is_seeded(impl):
    """The same seed draws the same minibatches."""
    a, b = impl.ReplayBuffer(50, (1,), seed=7), impl.ReplayBuffer(50, (1,), seed=7)
    for D in (a, b):
        for t in range(50):
            D.add([t], 0, 0.0, [t], False)
    np.testing.assert_array_equal(a.sample(32)[0], b.sample(32)[0])


# ---------------------------------------------------------------------------- targets
def test_dqn_targets_do_not_bootstrap_from_terminal_states(impl):
    """y = R for a terminal S', R + gamma * max_a Q_target(S', a) otherwise."""
    q_next = np.array([[1.0, 5.0], [7.0, 2.0], [3.0, 3.0]])
    y = impl.dqn_targets(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0, 0.0]), q_next, 0.9)
    np.testing.assert_allclose(y, [1.0 + 0.9 * 5.0, 2.0, 3.0 + 0.9 * 3.0])


def test_double_dqn_targets_evaluate_the_online_argmax_with_the_target_network(impl):
    """Double DQN: the online network picks a*, the target network's value of a* is used."""
    q_next_target = np.array([[1.0, 5.0], [7.0, 2.0]])
    q_next_online = np.array([[9.0, 0.0], [0.0, 9.0]])  # picks the target's smaller value
    y = impl.dqn_targets(np.zeros(2), np.zeros(2), q_next_target, 1.0, next_q_online=q_next_online)
    np.testing.assert_allclose(y, [1.0, 2.0])


# ---------------------------------------------------------------------------- learning
@pytest.mark.parametrize("double", [False, True])
def test_dqn_learns_q_star_on_a_chain(impl, double):
    """On a 5-cell slippery chain with one-hot observations, the Q-network approaches Q* from value iteration.

    Exploration is uniformly random (epsilon = 1, off-policy Q-learning needs no greedy
    behaviour), so every non-terminal (s, a) is sampled often; the regression then contracts
    to Q* like tabular Q-learning. The tolerance of 0.05 (values are in [0, 1]) leaves room
    for the fluctuation of a constant step size.
    """
    mdp = chain_mdp()
    gamma = 0.9
    Q_star = q_from_v(mdp, value_iteration(mdp, gamma, theta=1e-12).V, gamma)
    result = impl.dqn(
        one_hot_env(mdp, max_episode_steps=20), hidden=(32,), lr=3e-3, gamma=gamma, batch_size=64,
        buffer_size=5000, learning_starts=200, target_update_interval=100, tau=1.0, n_step=1, epsilon=1.0,
        double=double, loss="mse", total_steps=4000, seed=0,
    )
    Q = result.q_network.predict(np.eye(mdp.n_states))
    non_terminal = ~mdp.terminal
    assert np.max(np.abs(Q[non_terminal] - Q_star[non_terminal])) < 0.05


@pytest.mark.parametrize("n_step", [1, 3])
def test_dqn_bootstraps_on_truncation(impl, n_step):
    """A time-limit truncation is not terminal: the learned value is that of the endless task.

    One state, reward 1 per step, gamma = 0.5, episodes cut after 5 steps: v = 1 / (1 - 0.5) = 2.
    Treating truncation as termination would instead converge to about 1.67, the fixed point of
    q = 1 + 0.5 * (4/5) * q (one target in five would not bootstrap). With n-step returns the
    last returns of an episode are shorter and must bootstrap with gamma^k, k < n.
    """
    loop = TabularMDP([[[(1.0, 0, 1.0, False)], [(1.0, 0, 1.0, False)]]], name="loop")
    for env in (one_hot_env(loop, 5),  # TabularEnv's own truncation
                gym.wrappers.TimeLimit(gym.wrappers.FlattenObservation(loop.to_env()), 5)):  # gymnasium's TimeLimit
        result = impl.dqn(env, hidden=(8,), lr=1e-2, gamma=0.5, batch_size=32, buffer_size=1000, learning_starts=100,
                          target_update_interval=20, tau=1.0, epsilon=1.0, loss="mse", total_steps=2000, seed=0,
                          n_step=n_step)
        assert np.all(result.episode_lengths == 5)
        np.testing.assert_allclose(result.q_network.predict(np.ones(1)), 2.0, atol=0.03)


def test_same_seed_gives_bit_identical_results(impl):
    """Network, exploration, replay and env are all seeded from one generator: two runs agree to the bit."""
    runs = [impl.dqn(gym.make("CartPole-v1"), total_steps=1500, learning_starts=300, seed=3, double=True,
                     eval_env=gym.make("CartPole-v1"), eval_interval=500, eval_episodes=2) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].q_network.flat_params, runs[1].q_network.flat_params)
    np.testing.assert_array_equal(runs[0].losses, runs[1].losses)
    np.testing.assert_array_equal(runs[0].episode_returns, runs[1].episode_returns)
    np.testing.assert_array_equal(runs[0].eval_returns, runs[1].eval_returns)
    other = impl.dqn(gym.make("CartPole-v1"), total_steps=1500, learning_starts=300, seed=4)
    assert not np.array_equal(other.q_network.flat_params, runs[0].q_network.flat_params)


def test_fast_env_path_gives_the_same_transitions(impl):
    """Stepping env.unwrapped under gym.make's plain wrappers gives the same run as the full wrapper stack.

    RecordEpisodeStatistics is not one of the plain wrappers, so that env is stepped as given;
    both runs must agree bit for bit, including where TimeLimit truncates (Acrobot's 500 steps).
    """
    kwargs = dict(total_steps=1200, learning_starts=200, seed=0, hidden=(16,))
    fast = impl.dqn(gym.make("Acrobot-v1"), **kwargs)
    slow = impl.dqn(gym.wrappers.RecordEpisodeStatistics(gym.make("Acrobot-v1")), **kwargs)
    assert 500 in fast.episode_lengths.tolist()  # at least one truncated episode
    np.testing.assert_array_equal(fast.episode_lengths, slow.episode_lengths)
    np.testing.assert_array_equal(fast.q_network.flat_params, slow.q_network.flat_params)


def test_budget_in_episodes_and_callback_stop(impl):
    """n_episodes bounds the episodes; a callback returning True stops after that episode."""
    result = impl.dqn(gym.make("CartPole-v1"), n_episodes=7, learning_starts=100, seed=0)
    assert len(result.episode_returns) == 7
    assert result.total_steps == result.episode_lengths.sum() == result.episode_end_steps[-1]
    seen = []
    stopped = impl.dqn(gym.make("CartPole-v1"), total_steps=10_000, seed=0,
                       callback=lambda info: seen.append(info["episode"]) or info["episode"] == 3)
    assert len(stopped.episode_returns) == 3 and seen == [1, 2, 3]


def test_evaluation_history_is_recorded(impl):
    """Evaluations run every eval_interval steps with eval_episodes greedy episodes each."""
    result = impl.dqn(gym.make("CartPole-v1"), total_steps=2000, learning_starts=500, seed=0,
                      eval_env=gym.make("CartPole-v1"), eval_interval=500, eval_episodes=3)
    np.testing.assert_array_equal(result.eval_steps, [500, 1000, 1500, 2000])
    assert result.eval_returns.shape == (4, 3)
    assert np.all(np.diff(result.eval_seconds) >= 0) and result.train_seconds >= result.eval_seconds[-1]


# ---------------------------------------------------------------------------- agent
def test_agent_save_load_round_trip_is_exact(impl, tmp_path):
    """A saved and loaded agent has bit-identical Q-values and the same greedy actions."""
    result = impl.dqn(gym.make("CartPole-v1"), total_steps=800, learning_starts=200, seed=0)
    path = result.save(tmp_path / "agent")
    loaded = impl.DQNAgent.load(path)
    np.testing.assert_array_equal(loaded.q_network.flat_params, result.q_network.flat_params)
    obs = np.random.default_rng(0).normal(size=(20, 4))
    np.testing.assert_array_equal(loaded.q_values(obs), result.agent.q_values(obs))
    assert [loaded.act(o) for o in obs] == [result.act(o) for o in obs]
    with np.load(path, allow_pickle=False) as data:
        assert all(data[key].dtype != object for key in data.files)


def test_agent_evaluate_is_seeded_and_greedy(impl):
    """evaluate returns one return per episode; the same seed replays the same episodes."""
    result = impl.dqn(gym.make("CartPole-v1"), total_steps=600, learning_starts=200, seed=0)
    a = result.evaluate(gym.make("CartPole-v1"), n_episodes=4, seed=1)
    b = result.agent.evaluate(gym.make("CartPole-v1"), n_episodes=4, seed=1)
    assert a.shape == (4,)
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------- errors
def test_refuses_discrete_observations_with_a_hint(impl):
    """A Discrete observation space is refused with a TypeError naming the fix (one-hot encoding)."""
    with pytest.raises(TypeError, match="Box observation space.*FlattenObservation"):
        impl.dqn(gym.make("FrozenLake-v1"), total_steps=10)


def test_refuses_continuous_actions(impl):
    """A Box action space (Pendulum) is refused with a TypeError: DQN needs finitely many actions."""
    with pytest.raises(TypeError, match="Discrete action space"):
        impl.dqn(gym.make("Pendulum-v1"), total_steps=10)


@pytest.mark.parametrize("kwargs", [dict(gamma=1.5), dict(batch_size=0), dict(loss="l1"), dict(total_steps=0),
                                    dict(target_update_interval=0), dict(optimizer="lbfgs")])
def test_refuses_bad_hyperparameters(impl, kwargs):
    """Out-of-range hyperparameters raise ValueError before any training."""
    with pytest.raises(ValueError):
        impl.dqn(gym.make("CartPole-v1"), **{"total_steps": 10, **kwargs})


# ---------------------------------------------------------------------------- CartPole
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tuned_defaults_solve_cartpole(impl, seed):
    """With the tuned defaults, DQN reaches a mean greedy return >= 475 over 20 episodes within the default budget.

    CartPole-v1 counts as solved at an average of 475 (of at most 500). Evaluation uses a
    separate env every 2,500 steps; the run stops at the first evaluation that passes.
    Fixed seeds make the test deterministic.
    """
    result = impl.dqn(gym.make("CartPole-v1"), seed=seed, eval_env=gym.make("CartPole-v1"), eval_episodes=20,
                      callback=lambda info: info.get("eval_returns") is not None and info["eval_returns"].mean() >= 475)
    assert result.eval_returns.mean(axis=1).max() >= 475
