"""sutton.wrappers: Discretize (Box observations -> one Discrete index)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sutton.wrappers import Discretize


class BoxEnv(gym.Env):
    """A stand-in env with a given Box observation space (only its space matters here)."""

    action_space = gym.spaces.Discrete(2)

    def __init__(self, low, high):
        self.observation_space = gym.spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.low.copy(), {}

    def step(self, action):
        return self.observation_space.high.copy(), 0.0, True, False, {}


def mountain_car(**kwargs) -> Discretize:
    return Discretize(gym.make("MountainCar-v0"), **kwargs)


# ---------------------------------------------------------------- indices
def test_seed_mountain_car_widths_give_18_by_14_bins():
    """Widths 0.1 and 0.01 over [-1.2, 0.6] x [-0.07, 0.07] are 18 x 14 bins, despite float32 bounds
    that overshoot a whole number of widths by about 1e-7."""
    env = mountain_car(widths=[0.1, 0.01])
    assert env.n_bins == (18, 14)
    assert env.observation_space == gym.spaces.Discrete(252)


@pytest.mark.parametrize("kwargs", [{"widths": [0.1, 0.01]}, {"bins": 7}, {"bins": [1, 5]}])
def test_edge_values_map_into_valid_indices(kwargs):
    """The bounds themselves, values beyond them and infinities all land in the first or last bin."""
    env = mountain_car(**kwargs)
    low, high = env.low, env.high
    n_pos, n_vel = env.n_bins
    corners = {
        (low[0], low[1]): (0, 0),
        (high[0], high[1]): (n_pos - 1, n_vel - 1),
        (low[0] - 5, high[1] + 5): (0, n_vel - 1),
        (np.inf, -np.inf): (n_pos - 1, 0),
        (np.nextafter(high[0], -np.inf), low[1]): (n_pos - 1, 0),
    }
    for (x, v), expected in corners.items():
        obs = np.array([x, v])
        assert env.bin_of(obs) == expected
        assert env.observation_space.contains(env.observation(obs))


@given(st.lists(st.floats(allow_nan=False, width=32), min_size=2, max_size=2))
def test_every_observation_gets_a_valid_index(values):
    """Any float observation, however far out, maps into 0 .. n - 1."""
    env = mountain_car(widths=[0.1, 0.01])
    index = env.observation(np.array(values, dtype=np.float32))
    assert 0 <= index < env.observation_space.n


def test_bins_are_half_open_on_the_left():
    """A value exactly on an inner edge belongs to the bin above it: [low + k w, low + (k + 1) w)."""
    env = Discretize(BoxEnv([0.0, 0.0], [4.0, 1.0]), bins=[4, 1])
    assert [env.bin_of(np.array([x, 0.5]))[0] for x in (0.0, 0.999, 1.0, 2.0, 3.0, 3.999, 4.0)] == [0, 0, 1, 2, 3, 3, 3]


def test_cells_are_numbered_row_major():
    """The index is numpy's ravel_multi_index of the bin tuple (the last dimension varies fastest)."""
    env = Discretize(BoxEnv([0, 0, 0], [1, 1, 1]), bins=[2, 3, 4])
    rng = np.random.default_rng(0)
    for obs in rng.uniform(0, 1, size=(50, 3)):
        assert env.observation(obs) == np.ravel_multi_index(env.bin_of(obs), (2, 3, 4))
    assert env.observation_space.n == 24


def test_widths_and_counts_agree_when_the_width_divides_the_range():
    env_w = Discretize(BoxEnv([-1.0, 0.0], [1.0, 3.0]), widths=[0.5, 1.0])
    env_n = Discretize(BoxEnv([-1.0, 0.0], [1.0, 3.0]), bins=[4, 3])
    assert env_w.n_bins == env_n.n_bins == (4, 3)
    for obs in np.random.default_rng(1).uniform([-2, -1], [2, 4], size=(100, 2)):
        assert env_w.observation(obs) == env_n.observation(obs)


def test_reset_and_step_return_discrete_observations():
    env = mountain_car(bins=10)
    obs, _ = env.reset(seed=0)
    assert isinstance(obs, int) and env.observation_space.contains(obs)
    obs, *_ = env.step(1)
    assert isinstance(obs, int) and env.observation_space.contains(obs)


def test_nan_observation_is_an_error():
    with pytest.raises(ValueError, match="NaN"):
        mountain_car(bins=5).observation(np.array([np.nan, 0.0]))


# ---------------------------------------------------------------- refusals
def test_absurd_number_of_states_is_refused_with_the_count():
    """The seed's CartPole bins (width 0.0001 in all four dimensions) would make 2.25e18 states."""
    with pytest.raises(ValueError, match=r"2,252,006,400,000,000,000 states \(96000 x 40000 x 8378 x 70000"):
        Discretize(gym.make("CartPole-v1"), widths=1e-4, low=[None, -2.0, None, -3.5], high=[None, 2.0, None, 3.5])


def test_unbounded_dimension_needs_bounds():
    with pytest.raises(ValueError, match="dimension 1 .* is unbounded"):
        Discretize(gym.make("CartPole-v1"), bins=10)
    env = Discretize(gym.make("CartPole-v1"), bins=10, low=[None, -3.0, None, -3.5], high=[None, 3.0, None, 3.5])
    assert env.observation_space.n == 10**4


@pytest.mark.parametrize("kwargs, message", [
    ({}, "exactly one"),
    ({"bins": 3, "widths": 0.1}, "exactly one"),
    ({"bins": 0}, "positive integers"),
    ({"bins": [2, 2.5]}, "positive integers"),
    ({"widths": [0.1, -0.01]}, "positive numbers"),
    ({"bins": [2, 2, 2]}, "3 entries"),
    ({"bins": 2, "low": [0.0, 0.1], "high": [0.0, 0.2]}, "not below"),
    ({"bins": 2, "max_states": 0}, "max_states"),
])
def test_malformed_bins_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mountain_car(**kwargs)


def test_non_box_observations_are_refused():
    with pytest.raises(TypeError, match="Box"):
        Discretize(gym.make("Taxi-v4"), bins=3)


# ---------------------------------------------------------------- sparse numbering
def test_sparse_numbers_cells_in_order_of_first_visit():
    """sparse=True gives each new cell the next free index, as a dictionary Q table does."""
    env = Discretize(BoxEnv([0.0], [1.0]), widths=0.1, sparse=True, max_states=3)
    assert env.observation_space.n == 3
    assert [env.observation(np.array([x])) for x in (0.55, 0.05, 0.56, 0.95, 0.01)] == [0, 1, 0, 2, 1]
    assert env.n_visited == 3
    with pytest.raises(RuntimeError, match="max_states=3"):
        env.observation(np.array([0.35]))


def test_sparse_mode_accepts_the_seed_bins():
    """With sparse=True the seed's 2.25e18-cell grid is fine: only visited cells need an index."""
    env = Discretize(gym.make("CartPole-v1"), widths=1e-4, low=[None, -2.0, None, -3.5], high=[None, 2.0, None, 3.5],
                     sparse=True, max_states=1000)
    obs, _ = env.reset(seed=0)
    assert obs == 0 and env.n_cells == 2_252_006_400_000_000_000
    assert env.step(0)[0] == 1
