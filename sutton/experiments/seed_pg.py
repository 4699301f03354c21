"""The seed notebook's policy-gradient experiments, reproduced with :func:`sutton.pg_batch.batch_reinforce`.

Three experiments, each with the seed's hyperparameters (read from its calls) and several seeds:

* ``seed-pg-mountaincar``: the linear agent with one parameter (``x = a sign(v)``) under the
  four reward systems, 5 agents each (the seed trained 5), with the seed's uniform noise on
  theta after every batch and its theta reset; and the two-parameter agent (sign of velocity,
  "left measure" of position).
* ``seed-pg-linear``: the general linear agent (``x = a [s, (s^2,) 1]``) on CartPole-v1 and
  Acrobot-v1, simple vs quadratic features, plus this package's tuned linear setting on CartPole.
* ``seed-pg-nn``: the Keras agent ("simple": one hidden layer of 3 ReLUs; "complex": 5-5),
  RMSprop(0.1), batches of 200 episodes, returns standardised, on MountainCar with the velocity
  reward, CartPole-v1 and Acrobot-v1; plus this package's tuned neural setting on CartPole.

How the seed's agents map onto ``batch_reinforce``: linear agents sum
``lr * G_t * gamma^t * grad ln pi`` over the batch and step by plain ascent
(``reduction="sum"``); the Keras agents minimise the mean of ``G_t``-weighted cross-entropy with
RMSprop and no ``gamma^t`` (``reduction="mean"``, ``discount_gradient=False``,
``optimizer=RMSprop(0.1)``), with Keras' default Glorot-uniform weights. All standardise the
returns of each batch.

Departures, each for speed or because gymnasium changed: episodes of a batch run in parallel on
numpy vector envs (gymnasium's ``CartPoleVectorEnv``, and :mod:`sutton.experiments._vector_envs`
for MountainCar and Acrobot; same dynamics, checked against gymnasium in the tests); "goal
reached" is gymnasium's ``terminated`` (the seed used ``steps < 200``); learning curves are
trailing 100-episode means (the seed plotted the mean of all episodes so far).

"Solved" is the seed's criterion for CartPole-v1: 100 consecutive training episodes with a return
of at least 475, counted from the first episode of that streak (the seed's ``get_streak``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from sutton.approximation import SoftmaxLinearPolicy, SoftmaxMLPPolicy
from sutton.experiments import batch_progress, experiment, progress
from sutton.experiments._checks import Check, sd_of_one_run
from sutton.experiments._plotting import moving_average, save
from sutton.experiments._vector_envs import AcrobotVectorEnv, MountainCarVectorEnv
from sutton.features import general_features, mountain_car_2d_features, mountain_car_velocity_features
from sutton.optimizers import Adam, RMSprop
from sutton.pg_batch import batch_reinforce

#: The seed's episode counts per batch: 100 for its linear agents, 200 for its Keras agents.
LINEAR_BATCH, NN_BATCH = 100, 200
#: What the seed reported for CartPole-v1 (start of the first 100-episode streak at >= 475).
SEED_SOLVED_NN, SEED_SOLVED_LINEAR = 1601, 2398


def solved_episode(scores: np.ndarray, threshold: float = 475.0, window: int = 100) -> int | None:
    """The seed's ``get_streak``: the (1-based) first episode of the first ``window`` consecutive scores >= threshold.

    Example:
        >>> solved_episode(np.array([10] * 5 + [500] * 100))
        6
        >>> solved_episode(np.array([500] * 99)) is None
        True
    """
    good = np.asarray(scores) >= threshold
    streak = 0
    for i, ok in enumerate(good):
        streak = streak + 1 if ok else 0
        if streak >= window:
            return i + 2 - window
    return None


#: Learning curves are stored as the trailing 100-episode mean at every 10th episode (small JSON).
CURVE_STEP, CURVE_WINDOW = 10, 100
#: What the seed-pg learning-curve figures draw, said on each figure.
CURVE_NOTE = ("Lines: median over the seeds at every episode; band: their min-max. Every seed trains for all its "
              "episodes (none stops when solved);\neach seed's curve is its trailing 100-episode mean "
              "(before episode 100, the mean of the episodes so far)")


def _curve(values: np.ndarray) -> np.ndarray:
    """The trailing 100-episode mean at episodes 10, 20, ... (what the plots draw), rounded to 3 decimals."""
    return np.round(moving_average(values, CURVE_WINDOW)[CURVE_STEP - 1::CURVE_STEP], 3)


def _cartpole(n_envs: int):
    return gym.make_vec("CartPole-v1", num_envs=n_envs, vectorization_mode="vector_entry_point")


def returns_record(returns: np.ndarray, cartpole: bool) -> dict:
    """What a run keeps: the learning curve, the last-100 mean return and (CartPole) the episode it was solved."""
    return {"curve": _curve(returns), "last100": float(np.mean(returns[-100:])),
            "solved": solved_episode(returns) if cartpole else None}


def spread(values: list, fmt: str = "{:.0f}") -> str:
    """'median [min-max] (n/N)' over seeds; None values (not solved) are counted and left out."""
    finite = [v for v in values if v is not None]
    if not finite:
        return f"none of {len(values)}"
    text = f"{fmt.format(np.median(finite))} [{fmt.format(min(finite))}-{fmt.format(max(finite))}]"
    return text + ("" if len(finite) == len(values) else f" ({len(finite)}/{len(values)} seeds)")


def median_over_seeds(curves: list) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """The median and min-max of several seeds' curves, over one fixed set of seeds at every point.

    The seeds of one setting all train for the same number of episodes (nothing stops early),
    so every point is over all of them. Should some curve be shorter, the summary is cut where
    the shortest one ends, never computed over the seeds that are left, and the returned note
    says so (it goes into the legend).

    Returns:
        ``(median, low, high, note)``; ``note`` is e.g. ``"median of 5 seeds"``.

    Example:
        >>> median_over_seeds([[1, 2, 3], [3, 4, 5], [2, 9, 9]])[0]
        array([2., 4., 5.])
        >>> median_over_seeds([[1, 2, 3], [3, 4]])[3]
        'median of 2 seeds, cut at point 2 where the shortest run ends'
    """
    curves = [np.asarray(c, dtype=float) for c in curves]
    n = min(len(c) for c in curves)
    stack = np.array([c[:n] for c in curves])
    note = f"median of {len(curves)} seeds"
    if any(len(c) != n for c in curves):
        note += f", cut at point {n} where the shortest run ends"
    return np.median(stack, axis=0), stack.min(axis=0), stack.max(axis=0), note


def _summaries(runs: list[dict], solved_note: str, other: Callable[[str, list[dict], str], str]) -> dict:
    """One line per setting: for CartPole the episode it was solved at (and ``solved_note``), else ``other(...)``.

    ``other(key, items, last)`` gets the setting's name, its per-seed records and their
    last-100 mean return already formatted.
    """
    summary = {}
    for key in runs[0]:
        items = [r[key] for r in runs]
        last = spread([i["last100"] for i in items], "{:.1f}")
        if key.startswith("CartPole"):
            summary[key] = (f"solved at episode {spread([i['solved'] for i in items])} "
                            f"({solved_note}); last-100 mean return {last}")
        else:
            summary[key] = other(key, items, last)
    return summary


def _solved_checks(runs: list[dict], seed_key: str, seed_episode: int) -> list[Check]:
    """Episodes to solve CartPole, median over seeds, against the seed's one run (for ``seed_key``)."""
    found = []
    for key in runs[0]:
        if not key.startswith("CartPole"):
            continue
        solved = np.array([np.inf if r[key]["solved"] is None else r[key]["solved"] for r in runs], dtype=float)
        finite = solved[np.isfinite(solved)]
        compared = key == seed_key
        tolerance = 3 * sd_of_one_run(finite) if compared and finite.size > 1 else 0.0
        found.append(Check(
            f"{key}: episode that starts the first 100-episode streak at >= 475, median of {len(runs)} seeds",
            np.median(solved),
            float(seed_episode) if compared else None,
            "the seed notebook's one run" if compared else "the seed ran no such setting",
            tolerance, "3 standard deviations of one run over our seeds: the seed's number is one run"
            + ("" if finite.size == solved.size else " (sd of the seeds that solved it; a seed that never did counts "
                   "as infinitely many episodes in the median)") if compared else ""))
    return found


def curve_panel(ax, runs: list[dict], key: str, label: str, color: str, field: str = "curve"):
    """Each seed's stored learning curve (trailing 100-episode mean): the median over seeds, with the min-max band."""
    curves = [r[key][field] for r in runs if key in r]
    median, low, high, note = median_over_seeds(curves)
    x = CURVE_STEP * np.arange(1, len(median) + 1)
    note = note.replace(f"point {len(median)}", f"episode {x[-1]}")
    ax.plot(x, median, color=color, lw=1.2, label=f"{label}: {note}")
    if len(curves) > 1:
        ax.fill_between(x, low, high, color=color, alpha=0.15, lw=0)


# ============================================================================ seed-pg-mountaincar
#: The seed's calls: (reward system, gamma, number of batches); lr 1e-2, 100 episodes per batch.
MOUNTAIN_CAR_RUNS = (("default", 0.99, 30), ("distance from bottom", 0.99, 10),
                     ("1 for finish", 1.0, 20), ("speed for finish", 1.0, 20))
MOUNTAIN_CAR_2D_RUN = ("speed for finish", 1.0, 20)
MOUNTAIN_CAR_LR = 1e-2
MOUNTAIN_CAR_NOISE = 1.0  # the seed: theta += uniform(-1, 1) after every batch
RESET_SCALE = 0.1  # the seed: theta <- normal(0, 0.1) when it resets
#: What the seed wrote about each run (it printed no table).
MOUNTAIN_CAR_SEED_SAID = {
    "default": "needed a theta reset in most runs; once the goal is reached theta grows, ~120 steps",
    "distance from bottom": "consistent, no resets needed, reaches the goal quickly",
    "1 for finish": "better than default, fewer resets, learns more quickly",
    "speed for finish": "no significant improvement over '1 for finish'",
    "2-D, speed for finish": "no improvement over the 1-D agent; needs more training",
}


def _theta_reset(n_batches: int, resets: list):
    """The seed's rule: at batches int(n/3), 2 int(n/3), ... reset theta if the batch's last episode missed the goal."""
    every = max(int(n_batches / 3), 1)

    def callback(batch: int, policy: Any, lengths: np.ndarray, terminated: np.ndarray,
                 rng: np.random.Generator) -> None:
        if (batch + 1) % every == 0 and not terminated[-1]:
            policy.theta[:] = rng.normal(0.0, RESET_SCALE, size=policy.theta.shape)
            resets.append(batch)

    return callback


def _mountain_car_agent(system: str, gamma: float, n_batches: int, two_d: bool, seed: int, quick: bool) -> dict:
    batch = 10 if quick else LINEAR_BATCH
    n_batches = 3 if quick else n_batches
    features = mountain_car_2d_features() if two_d else mountain_car_velocity_features()
    policy = SoftmaxLinearPolicy(features)  # theta = 0, as the seed
    resets: list[int] = []
    result = batch_reinforce(MountainCarVectorEnv(batch, reward_system=system), policy, MOUNTAIN_CAR_LR, gamma,
                             n_batches, batch, exploration_noise=MOUNTAIN_CAR_NOISE,
                             callback=batch_progress(n_batches, f"MountainCar {system}",
                                                     _theta_reset(n_batches, resets)),
                             seed=seed, record_history=True)
    lengths = result.episode_lengths
    reached = np.flatnonzero(result.episode_terminated)
    return {"theta_history": np.round(result.theta_history, 4), "steps_curve": _curve(lengths), "resets": resets,
            "first_goal_episode": int(reached[0]) + 1 if reached.size else None,
            "last100_steps": float(lengths[-100:].mean()),
            "last100_goal_fraction": float(result.episode_terminated[-100:].mean())}


def checks_mountain_car(runs: list[dict], summary: dict) -> list[Check]:
    """The default reward's episode length against the seed's "~120 steps"; the others are words only."""
    found = []
    for key in runs[0]:
        steps = np.array([r[key]["last100_steps"] for r in runs])
        compared = key == "default"
        found.append(Check(f"MountainCar {key} reward: mean steps of the last 100 episodes, median of {len(runs)} "
                           "seeds", np.median(steps), 120.0 if compared else None,
                           f"the seed notebook: {MOUNTAIN_CAR_SEED_SAID[key]}", 3 * sd_of_one_run(steps)
                           if compared else 0.0, "3 standard deviations of one run over our seeds: the seed's number "
                           "is one run" if compared else ""))
    return found


def summarize_mountain_car(runs: list[dict], quick: bool) -> dict:
    summary = {"columns": "last-100 mean steps median [min-max] | goal rate last 100 | final theta | resets | "
                          "first goal episode || the seed said"}
    for key in runs[0]:
        agents = [r[key] for r in runs]
        final_theta = np.array([a["theta_history"][-1] for a in agents])
        theta_text = " ".join(spread(list(final_theta[:, j]), "{:.1f}") for j in range(final_theta.shape[1]))
        summary[key] = (
            f"{spread([a['last100_steps'] for a in agents])} | "
            f"{np.mean([a['last100_goal_fraction'] for a in agents]):.0%} | theta {theta_text} | "
            f"{sum(len(a['resets']) for a in agents)} resets in {len(agents)} agents | "
            f"{spread([a['first_goal_episode'] for a in agents])} || {MOUNTAIN_CAR_SEED_SAID[key]}"
        )
    return summary


def plot_mountain_car(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    keys = list(runs[0])
    fig, axes = plt.subplots(2, len(keys), figsize=(3.3 * len(keys), 5.6))
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(runs)))
    for col, key in enumerate(keys):
        top, bottom = axes[0, col], axes[1, col]
        for agent, color in zip(runs, colors):
            history = np.asarray(agent[key]["theta_history"])
            for j, ls in zip(range(history.shape[1]), ("-", "--")):
                top.plot(history[:, j], color=color, lw=1, ls=ls)
            steps = np.asarray(agent[key]["steps_curve"])
            bottom.plot(CURVE_STEP * np.arange(1, len(steps) + 1), steps, color=color, lw=1)
        top.set_title(key, fontsize=9)
        top.set_xlabel("batch (100 episodes)", fontsize=8)
        bottom.set_xlabel("episode", fontsize=8)
        bottom.set_ylim(80, 205)
    axes[1, 0].legend([plt.Line2D([], [], color=c, lw=1) for c in colors], [f"seed {i}" for i in range(len(runs))],
                      fontsize=7, loc="lower left")
    axes[0, 0].set_ylabel("θ (2-D: dashed = left measure)")
    axes[1, 0].set_ylabel("steps to done\n(trailing 100-episode mean)")
    fig.suptitle(f"Seed notebook: linear REINFORCE on MountainCar-v0, {len(runs)} agents (one per seed, no summary "
                 "line) per reward system; steps: each agent's trailing 100-episode mean", fontsize=11)
    fig.tight_layout()
    return [save(fig, out_dir / "seed_pg_mountaincar.png")]


@experiment("seed-pg-mountaincar", chapter=13, summarize=summarize_mountain_car, plot=plot_mountain_car, seeds=5,
            checks=checks_mountain_car)
def run_mountain_car(seed: int, quick: bool) -> dict:
    """Seed notebook: linear policy-gradient agents on MountainCar-v0 under four reward systems

    The seed's 1-parameter agent (x = a sign(v)) with the reward systems default, distance from
    bottom, 1 for finish and speed for finish (lr 1e-2, batches of 100, its batch counts and
    gammas, uniform noise on theta, theta reset at a third of the batches when the goal was
    missed), and its 2-parameter agent; one agent per seed, 5 seeds as the seed's 5 agents.
    """
    out = {}
    for system, gamma, n_batches in progress(MOUNTAIN_CAR_RUNS, desc=f"seed {seed}"):
        out[system] = _mountain_car_agent(system, gamma, n_batches, False, seed, quick)
    system, gamma, n_batches = MOUNTAIN_CAR_2D_RUN
    out["2-D, speed for finish"] = _mountain_car_agent(system, gamma, n_batches, True, seed, quick)
    return out


# ============================================================================ seed-pg-linear
#: The seed's calls of its general linear agent: (env, lr, gamma, batches of 100).
LINEAR_RUNS = (("CartPole-v1", 0.5, 0.99, 150), ("Acrobot-v1", 0.1, 0.99, 50))
#: This package's tuned linear setting for CartPole: the seed's features and summed ascent, but
#: batches of 20 episodes, lr 0.3 and no gamma^t factor (late steps count as much as early ones).
TUNED_LINEAR = dict(batch=20, n_batches=150, lr=0.3, gamma=0.99)
TUNED_LINEAR_LABEL = "CartPole-v1 tuned (batches of 20, lr 0.3, no gamma^t)"


def _linear_run(env_id: str, lr: float, gamma: float, n_batches: int, quadratic: bool, seed: int, quick: bool) -> dict:
    batch = 10 if quick else LINEAR_BATCH
    n_batches = 3 if quick else n_batches
    if env_id == "CartPole-v1":
        env, obs_dim, n_actions = _cartpole(batch), 4, 2
    else:
        env, obs_dim, n_actions = AcrobotVectorEnv(batch), 6, 3
    policy = SoftmaxLinearPolicy(general_features(obs_dim, n_actions, quadratic=quadratic))
    result = batch_reinforce(env, policy, lr, gamma, n_batches, batch, seed=seed,
                             callback=batch_progress(n_batches, f"{env_id} linear"))
    return returns_record(result.episode_returns, env_id == "CartPole-v1") | {"theta": result.theta}


def tuned_linear_cartpole(seed: int, quick: bool = False, n_batches: int | None = None) -> dict:
    """This package's tuned linear REINFORCE on CartPole-v1: the seed's agent with batches of 20, lr 0.3, no gamma^t."""
    s = TUNED_LINEAR
    n_batches = 5 if quick else (n_batches or s["n_batches"])
    policy = SoftmaxLinearPolicy(general_features(4, 2))
    result = batch_reinforce(_cartpole(s["batch"]), policy, s["lr"], s["gamma"], n_batches, s["batch"],
                             discount_gradient=False, seed=seed, callback=batch_progress(n_batches, "tuned linear"))
    return returns_record(result.episode_returns, True) | {"theta": result.theta}


def summarize_linear(runs: list[dict], quick: bool) -> dict:
    def acrobot(key: str, items: list[dict], last: str) -> str:
        best = " ".join(f"{max(i['curve']):.1f}" for i in items)
        return (f"last-100 mean return {last}; best trailing 100-episode mean per seed {best} "
                "(the seed showed a rising curve, no number)")

    return _summaries(runs, f"seed: {SEED_SOLVED_LINEAR}, its best linear model", acrobot)


def plot_linear(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for key, color in (("CartPole-v1 simple", "crimson"), ("CartPole-v1 quadratic", "orange"),
                       (TUNED_LINEAR_LABEL, "tab:blue")):
        curve_panel(left, runs, key, key.replace("CartPole-v1 ", ""), color)
    left.axhline(475, color="gray", ls="--", lw=1)
    left.axvline(SEED_SOLVED_LINEAR, color="gray", ls=":", lw=1)
    left.text(SEED_SOLVED_LINEAR, 300, " the seed\n solved at\n 2398", fontsize=8, color="gray")
    left.set_title("CartPole-v1, general linear agent", fontsize=10)
    for key, color in (("Acrobot-v1 simple", "crimson"), ("Acrobot-v1 quadratic", "orange")):
        curve_panel(right, runs, key, key.replace("Acrobot-v1 ", ""), color)
    right.set_title("Acrobot-v1, general linear agent", fontsize=10)
    for ax in (left, right):
        ax.set_xlabel("episode")
        ax.set_ylabel("return (trailing 100-episode mean)")
    left.legend(fontsize=8, loc="lower right")
    right.legend(fontsize=8, loc="center right")
    fig.suptitle(f"Seed notebook: linear REINFORCE. {CURVE_NOTE}", fontsize=10)
    fig.tight_layout()
    return [save(fig, out_dir / "seed_pg_linear.png")]


@experiment("seed-pg-linear", chapter=13, summarize=summarize_linear, plot=plot_linear, seeds=5,
            checks=lambda runs, summary: _solved_checks(runs, "CartPole-v1 simple", SEED_SOLVED_LINEAR))
def run_linear(seed: int, quick: bool) -> dict:
    """Seed notebook: the general linear policy-gradient agent on CartPole-v1 and Acrobot-v1

    The seed's general linear agent, x(s, a) = a [s, (s^2,) 1], batches of 100 episodes with
    standardised returns: CartPole-v1 (lr 0.5, gamma 0.99, 150 batches) and Acrobot-v1 (lr 0.1,
    50 batches), simple and quadratic features; plus this package's tuned linear setting on
    CartPole. Episodes to solve are compared with the seed's 2398.
    """
    out = {}
    for env_id, lr, gamma, n_batches in progress(LINEAR_RUNS, desc=f"seed {seed}"):
        for quadratic in (False, True):
            out[f"{env_id} {'quadratic' if quadratic else 'simple'}"] = _linear_run(env_id, lr, gamma, n_batches,
                                                                                    quadratic, seed, quick)
    out[TUNED_LINEAR_LABEL] = tuned_linear_cartpole(seed, quick)
    return out


# ============================================================================ seed-pg-nn
#: The seed's Keras networks: hidden-layer widths.
NETWORKS = {"simple": (3,), "complex": (5, 5)}
#: The seed's calls of its Keras agent: (label, env, network, gamma, batches of 200, reward).
NN_RUNS = (
    ("MountainCar-v0 velocity reward, simple", "MountainCar-v0", "simple", 0.9, 50),
    ("CartPole-v1 complex", "CartPole-v1", "complex", 0.9, 20),
    ("CartPole-v1 simple", "CartPole-v1", "simple", 0.9, 20),
    ("Acrobot-v1 complex", "Acrobot-v1", "complex", 0.99, 20),
    ("Acrobot-v1 simple", "Acrobot-v1", "simple", 0.99, 20),
)
NN_LR = 0.1
#: This package's tuned neural setting for CartPole: 16 tanh units, batches of 10, Adam(0.02), gamma 0.99,
#: the mean gradient without gamma^t.
TUNED_NN = dict(hidden=(16,), activation="tanh", batch=10, n_batches=300, lr=0.02, gamma=0.99)
TUNED_NN_LABEL = "CartPole-v1 tuned (16 tanh, Adam, batches of 10)"


def _nn_run(env_id: str, network: str, gamma: float, n_batches: int, seed: int, quick: bool) -> dict:
    batch = 10 if quick else NN_BATCH
    n_batches = 2 if quick else n_batches
    if env_id == "CartPole-v1":
        env, obs_dim, n_actions = _cartpole(batch), 4, 2
    elif env_id == "Acrobot-v1":
        env, obs_dim, n_actions = AcrobotVectorEnv(batch), 6, 3
    else:
        env, obs_dim, n_actions = MountainCarVectorEnv(batch, reward_system="velocity"), 2, 3
    policy = SoftmaxMLPPolicy(obs_dim, n_actions, hidden=NETWORKS[network], activation="relu",
                              init="glorot_uniform", seed=np.random.default_rng([seed, 1]))
    result = batch_reinforce(env, policy, None, gamma, n_batches, batch, reduction="mean", discount_gradient=False,
                             optimizer=RMSprop(NN_LR), seed=seed,
                             callback=batch_progress(n_batches, f"{env_id} {network}"))
    out = returns_record(result.episode_returns, env_id == "CartPole-v1")
    if env_id == "MountainCar-v0":  # the first and the last batch, for the summary
        out |= {"first_batch_score": float(result.episode_returns[:batch].mean()),
                "last_batch_score": float(result.episode_returns[-batch:].mean()),
                "last_batch_goal": float(result.episode_terminated[-batch:].mean()),
                "last_batch_steps": float(result.episode_lengths[-batch:].mean())}
    return out


def tuned_nn_cartpole(seed: int, quick: bool = False, n_batches: int | None = None) -> dict:
    """This package's tuned neural REINFORCE on CartPole-v1 (16 tanh units, batches of 10, Adam 0.02, gamma 0.99)."""
    s = TUNED_NN
    n_batches = 5 if quick else (n_batches or s["n_batches"])
    policy = SoftmaxMLPPolicy(4, 2, hidden=s["hidden"], activation=s["activation"],
                              seed=np.random.default_rng([seed, 1]))
    result = batch_reinforce(_cartpole(s["batch"]), policy, None, s["gamma"], n_batches, s["batch"],
                             reduction="mean", discount_gradient=False, optimizer=Adam(s["lr"]), seed=seed,
                             callback=batch_progress(n_batches, "tuned neural"))
    return returns_record(result.episode_returns, True)


def summarize_nn(runs: list[dict], quick: bool) -> dict:
    def other(key: str, items: list[dict], last: str) -> str:
        if key.startswith("MountainCar"):
            first = spread([i["first_batch_score"] for i in items], "{:.2f}")
            final = spread([i["last_batch_score"] for i in items], "{:.2f}")
            goal = spread([i["last_batch_goal"] for i in items], "{:.0%}")
            steps = spread([i["last_batch_steps"] for i in items], "{:.0f}")
            return (f"score (sum of |velocity|) first batch {first}, last batch {final}; last batch: goal "
                    f"reached in {goal} of episodes, mean steps {steps} "
                    "(the seed: 'closer and closer to the goal, albeit very slowly')")
        return f"last-100 mean return {last} (the seed: complex learned Acrobot, simple did not)"

    return _summaries(runs, f"seed: {SEED_SOLVED_NN} with 'complex'", other)


def plot_nn(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    curve_panel(axes[0], runs, "MountainCar-v0 velocity reward, simple", "simple (3 ReLU)", "darkblue")
    axes[0].set_ylabel("score = sum of |velocity| (trailing 100-episode mean)")
    axes[0].set_title("MountainCar-v0, reward = |velocity|", fontsize=10)
    for key, color in (("CartPole-v1 complex", "orange"), ("CartPole-v1 simple", "crimson"),
                       (TUNED_NN_LABEL, "tab:blue")):
        curve_panel(axes[1], runs, key, key.replace("CartPole-v1 ", ""), color)
    axes[1].axhline(475, color="gray", ls="--", lw=1)
    axes[1].axvline(SEED_SOLVED_NN, color="gray", ls=":", lw=1)
    axes[1].text(SEED_SOLVED_NN, 300, " the seed\n solved at\n 1601", fontsize=8, color="gray")
    axes[1].set_title("CartPole-v1", fontsize=10)
    for key, color in (("Acrobot-v1 complex", "orange"), ("Acrobot-v1 simple", "darkolivegreen")):
        curve_panel(axes[2], runs, key, key.replace("Acrobot-v1 ", ""), color)
    axes[2].set_title("Acrobot-v1", fontsize=10)
    for ax, loc in zip(axes, ("lower right", "lower right", "center right")):
        ax.set_xlabel("episode")
        ax.legend(fontsize=8, loc=loc)
    axes[1].set_ylabel("return (trailing 100-episode mean)")
    fig.suptitle(f"Seed notebook: neural REINFORCE (RMSprop 0.1, batches of 200). {CURVE_NOTE}", fontsize=10)
    fig.tight_layout()
    return [save(fig, out_dir / "seed_pg_nn.png")]


@experiment("seed-pg-nn", chapter=13, summarize=summarize_nn, plot=plot_nn, seeds=5,
            checks=lambda runs, summary: _solved_checks(runs, "CartPole-v1 complex", SEED_SOLVED_NN))
def run_nn(seed: int, quick: bool) -> dict:
    """Seed notebook: neural policy-gradient agents (simple 3, complex 5-5) on MountainCar, CartPole, Acrobot

    The seed's Keras REINFORCE re-done on sutton.nn: softmax MLPs with 3 or 5-5 ReLU units,
    RMSprop(0.1), batches of 200 episodes, standardised returns weighting a cross-entropy;
    MountainCar with the velocity reward (50 batches, gamma 0.9), CartPole-v1 (20 batches, gamma
    0.9) and Acrobot-v1 (20 batches, gamma 0.99); plus this package's tuned setting on CartPole.
    Episodes to solve are compared with the seed's 1601.
    """
    out = {}
    for label, env_id, network, gamma, n_batches in progress(NN_RUNS, desc=f"seed {seed}"):
        out[label] = _nn_run(env_id, network, gamma, n_batches, seed, quick)
    out[TUNED_NN_LABEL] = tuned_nn_cartpole(seed, quick)
    return out
