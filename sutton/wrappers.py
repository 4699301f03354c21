"""gymnasium wrappers used by the chapters and the seed experiments.

Each wrapper is a small, documented gymnasium ``Wrapper`` subclass; algorithms run on the
wrapped env like on any other.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__: list[str] = [
    "MOUNTAIN_CAR_REWARD_SYSTEMS",
    "DistanceFromBottomReward",
    "OneForFinishReward",
    "SpeedForFinishReward",
    "VelocityReward",
    "mountain_car_reward",
]


# ---------------------------------------------------------------------------- MountainCar rewards of the seed
#: The reward systems of the seed notebook's policy-gradient MountainCar experiments.
MOUNTAIN_CAR_REWARD_SYSTEMS = ("default", "distance from bottom", "1 for finish", "speed for finish", "velocity")

#: MountainCar's valley floor is near position -0.5 (the seed's "bottom of the well").
MOUNTAIN_CAR_BOTTOM = -0.5


class DistanceFromBottomReward(gym.Wrapper):
    """The seed's "distance from bottom": each step pays ``|position' + 0.5|``, the distance of the *next* state from the valley floor.

    A dense reward that grows as the car swings higher on either side. The env's own reward
    is kept in ``info["env_reward"]``.

    Example:
        >>> env = DistanceFromBottomReward(gym.make("MountainCar-v0"))
        >>> obs, _ = env.reset(seed=0)
        >>> obs, r, *_ = env.step(2)
        >>> bool(np.isclose(r, abs(obs[0] + 0.5)))
        True
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["env_reward"] = reward
        return obs, float(abs(obs[0] - MOUNTAIN_CAR_BOTTOM)), terminated, truncated, info


class OneForFinishReward(gym.Wrapper):
    """The seed's "1 for finish": every step pays 0, except the step that reaches the goal, which pays 1.

    An episode that is truncated (the 200-step limit) earns 0 in total. The seed decided
    "reached" by ``steps < 200``; here it is gymnasium's ``terminated``, which differs only
    for a goal reached on exactly the 200th step (the seed paid 0 for it).

    Example:
        >>> env = OneForFinishReward(gym.make("MountainCar-v0"))
        >>> _ = env.reset(seed=0)
        >>> env.step(2)[1]
        0.0
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["env_reward"] = reward
        return obs, 1.0 if terminated else 0.0, terminated, truncated, info


class SpeedForFinishReward(gym.Wrapper):
    """The seed's "speed for finish": 0 on every step; reaching the goal after ``steps`` steps pays ``log(max_episode_steps + 1 - steps)``.

    With MountainCar-v0's limit of 200 steps that is the seed's ``log(201 - steps)``: a
    200-step finish pays ``log 1 = 0``, a 100-step finish ``log 101``; the log keeps a 199-step
    finish from being worth twice a 200-step one. A truncated episode earns 0.

    Args:
        env: the env to wrap.
        max_episode_steps: the episode limit; read from ``env.spec`` when omitted.

    Raises:
        ValueError: no limit given and none in ``env.spec``.

    Example:
        >>> env = SpeedForFinishReward(gym.make("MountainCar-v0"))
        >>> env.max_episode_steps
        200
    """

    def __init__(self, env: gym.Env, max_episode_steps: int | None = None) -> None:
        super().__init__(env)
        if max_episode_steps is None:
            max_episode_steps = getattr(env.spec, "max_episode_steps", None)
        if max_episode_steps is None or max_episode_steps < 1:
            raise ValueError(
                "SpeedForFinishReward needs the episode limit: pass max_episode_steps "
                "(the env's spec has none)"
            )
        self.max_episode_steps = int(max_episode_steps)
        self._steps = 0

    def reset(self, **kwargs):
        self._steps = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        info["env_reward"] = reward
        bonus = float(np.log(max(self.max_episode_steps + 1 - self._steps, 1))) if terminated else 0.0
        return obs, bonus, terminated, truncated, info


class VelocityReward(gym.Wrapper):
    """The seed's velocity reward: each step pays ``|velocity|`` of the state the action was taken in.

    The seed's neural agent used it on MountainCar ("mountain"): it pays for building up
    speed, whichever the direction, and ignores the goal.

    Example:
        >>> env = VelocityReward(gym.make("MountainCar-v0"))
        >>> _ = env.reset(seed=0)                 # MountainCar starts at rest
        >>> obs, r, *_ = env.step(2)
        >>> r, bool(env.step(2)[1] == abs(obs[1]))
        (0.0, True)
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._speed = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._speed = float(abs(obs[1]))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["env_reward"] = reward
        speed, self._speed = self._speed, float(abs(obs[1]))
        return obs, speed, terminated, truncated, info


def mountain_car_reward(env: gym.Env, system: str) -> gym.Env:
    """Wrap ``env`` (MountainCar) with one of the seed's reward systems, by the seed's name.

    ``"default"`` returns ``env`` itself (-1 per step); the others are
    :class:`DistanceFromBottomReward`, :class:`OneForFinishReward`,
    :class:`SpeedForFinishReward` and :class:`VelocityReward`.

    Raises:
        ValueError: an unknown name (the message lists :data:`MOUNTAIN_CAR_REWARD_SYSTEMS`).

    Example:
        >>> mountain_car_reward(gym.make("MountainCar-v0"), "1 for finish").__class__.__name__
        'OneForFinishReward'
    """
    wrappers = {
        "default": None,
        "distance from bottom": DistanceFromBottomReward,
        "1 for finish": OneForFinishReward,
        "speed for finish": SpeedForFinishReward,
        "velocity": VelocityReward,
    }
    if system not in wrappers:
        raise ValueError(f"unknown reward system {system!r}; choose one of {MOUNTAIN_CAR_REWARD_SYSTEMS}")
    wrapper = wrappers[system]
    return env if wrapper is None else wrapper(env)
