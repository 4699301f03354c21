"""The seed notebook's tabular Q-learning (its ``QLearn``) on Taxi, MountainCar, CartPole and Acrobot.

The notebook ran one hand-written loop with a dictionary Q table on four gym environments.
Here the same runs use :func:`sutton.td.q_learning` with the notebook's hyperparameters:

======================  =====  =====  ===================================  ========  ===================
run (seed's env)        alpha  gamma  epsilon (linear 1 -> 0 over ...)     episodes  states
======================  =====  =====  ===================================  ========  ===================
Taxi-v2                 0.5    1      the first 1/5 of the episodes        20,000    Taxi's 500
MountainCar-v0          0.5    1      the first 1/3                        15,000    bins 0.1 x 0.01
CartPole-v0             0.8    1      the first 1/3                        15,000    bins 0.0001 (x4)
Acrobot-v1              0.1    1      the first 1/3                        5,000     bins 0.0001 (x6)
======================  =====  =====  ===================================  ========  ===================

Q starts uniform in (-1, 1), as the notebook's did (it drew a state's row on first sight).

What changed, and how each run is expressed here:

* **Taxi-v2 is gone** (gymnasium 1.4 has Taxi-v4). Taxi-v3 added a wall that v2's map lacked
  (between (1, 1) and (1, 2)); rewards, the 200-step limit and the start distribution are the
  same. The optimum over the start distribution is 8.46 on v2's map and 7.93 on v4's. We run
  both: gymnasium's Taxi-v4, and v2's map rebuilt as a :class:`~sutton.mdp.TabularMDP` (v4's
  model with the wall removed) simulated with the same 200-step limit.
* **MountainCar-v0** is unchanged. The seed's bins were ``round((x - low) / width)``; ours are
  ``floor`` (:class:`~sutton.wrappers.Discretize` with widths 0.1 and 0.01: 18 x 14 cells).
* **CartPole-v0** is now CartPole-v1 (limit 500 steps instead of 200). The seed's bins of width
  0.0001 make 2.25e18 cells (the seed clipped the velocities at -2 and -3.5 from below; we use
  +-2 and +-3.5), which ``Discretize`` refuses as a dense grid. The seed's dictionary only held
  the cells it visited, and ``Discretize(..., sparse=True)`` does the same: each new cell gets
  the next row of Q. We also run a coarse grid (1 x 1 x 6 x 12 bins on cart position, cart
  velocity, pole angle within +-0.21, pole velocity within +-3.5) with the same
  hyperparameters, to show that the bins, not tabular Q-learning, decide the outcome. The
  seed also had a bug there: its velocity bins always came from the episode's first state.
* **Acrobot-v1** is unchanged; bins of width 0.0001 in its six dimensions, sparse as for
  CartPole.
* **Episode ends**: the seed's update at the end of every episode was ``Q(S, A) = R``, also
  when the episode was only cut by the time limit; ``q_learning`` bootstraps on truncation
  and moves by alpha on termination (the book's update).

The seed reported the largest 100-episode average of a run; we report it too (over blocks
of 100 episodes), with the average of the last 100 episodes, and for Taxi the exact value of
the final greedy policy (policy evaluation on the model) beside the optimum.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from sutton.dp import policy_evaluation, value_iteration
from sutton.experiments import Experiment, register
from sutton.experiments._plotting import save
from sutton.mdp import TabularMDP
from sutton.models import taxi
from sutton.policies import linear_schedule
from sutton.td import q_learning, uniform_initial_values
from sutton.wrappers import Discretize

BLOCK = 100  # the seed's averaging window

#: What the seed notebook reported for each run.
SEED_REPORTED = {
    "taxi": "max 100-episode average above 9 (Taxi-v2)",
    "mountaincar": "hovers around -138 (max 100-episode average)",
    "cartpole": "poor",
    "acrobot": "poor, and very slow to train",
}

#: The seed's hyperparameters: (alpha, gamma, eps_mult, episodes); epsilon anneals from 1 to 0
#: over episodes / eps_mult episodes.
HYPERPARAMETERS = {
    "taxi": (0.5, 1.0, 5, 20_000),
    "mountaincar": (0.5, 1.0, 3, 15_000),
    "cartpole": (0.8, 1.0, 3, 15_000),
    "acrobot": (0.1, 1.0, 3, 5_000),
}
QUICK_EPISODES = {"taxi": 150, "mountaincar": 30, "cartpole": 100, "acrobot": 4}

SEED_WIDTH = 1e-4
CARTPOLE_LOW, CARTPOLE_HIGH = [None, -2.0, None, -3.5], [None, 2.0, None, 3.5]


# ---------------------------------------------------------------------------- Taxi
@lru_cache(maxsize=None)
def taxi_v4() -> TabularMDP:
    """gymnasium's Taxi-v4 model (built once per process)."""
    return taxi()


@lru_cache(maxsize=None)
def taxi_v2_map() -> TabularMDP:
    """Taxi with the map of gym's Taxi-v2: Taxi-v4's model without the wall between (1, 1) and (1, 2).

    Everything else (rewards, start distribution) is Taxi-v4's; only the east move from
    column 1 and the west move from column 2 in row 1 change.
    """
    v4 = taxi_v4()
    base = gym.make("Taxi-v4").unwrapped
    east, west = 2, 3
    transitions = [list(actions) for actions in v4.transitions]
    for s in range(v4.n_states):
        row, col, passenger, destination = base.decode(s)
        if row == 1 and col in (1, 2):
            a, col2 = (east, 2) if col == 1 else (west, 1)
            transitions[s][a] = [(1.0, int(base.encode(1, col2, passenger, destination)), -1.0, False)]
    mdp = TabularMDP(transitions, initial=v4.initial, labels=v4.labels, name="Taxi (v2 map)")
    return mdp


def start_value(mdp: TabularMDP, policy: np.ndarray, fallback: np.ndarray) -> float:
    """Exact undiscounted value of a deterministic policy, averaged over the start distribution.

    States the policy cannot reach from a start state do not matter; they get ``fallback``'s
    actions so that the gamma = 1 evaluation converges. A policy that loops forever on a
    reachable state is worth -inf (the two-array evaluation then stops at ``max_sweeps``; no
    path in Taxi is longer than a few dozen steps).
    """
    actions = policy.argmax(axis=1)
    reached = mdp.initial > 0
    frontier = list(np.flatnonzero(reached))
    while frontier:
        s = frontier.pop()
        for p, s_next, _, terminated in mdp.transitions[s][actions[s]]:
            if p > 0 and not terminated and not reached[s_next]:
                reached[s_next] = True
                frontier.append(s_next)
    try:
        V = policy_evaluation(mdp, np.where(reached[:, None], policy, fallback), gamma=1.0, theta=1e-10,
                              in_place=False, max_sweeps=1000).V
    except ValueError:
        return float("-inf")
    return float(mdp.initial @ V)


# ---------------------------------------------------------------------------- the runs
def _variants(env_name: str, n_episodes: int) -> dict:
    """name -> (make_env, model or None) for each variant of one experiment.

    Sparse grids get room for ``max_states`` cells: for Acrobot every observation of every
    episode (500 steps and a reset each), which is the most there can be; for CartPole two
    million, six times what the seed's bins visit in 15,000 episodes (a run that needs more
    stops with an error, it does not go wrong quietly).
    """
    if env_name == "taxi":
        return {"Taxi-v4 (gymnasium 1.4)": (lambda: gym.make("Taxi-v4"), taxi_v4),
                "Taxi-v2 map (rebuilt)": (lambda: taxi_v2_map().to_env(max_episode_steps=200), taxi_v2_map)}
    if env_name == "mountaincar":
        return {"MountainCar-v0, bins 0.1 x 0.01": (lambda: Discretize(gym.make("MountainCar-v0"), widths=[0.1, 0.01]), None)}
    if env_name == "cartpole":
        sparse = dict(widths=SEED_WIDTH, low=CARTPOLE_LOW, high=CARTPOLE_HIGH, sparse=True,
                      max_states=min(2_000_000, n_episodes * 501))
        coarse = dict(bins=[1, 1, 6, 12], low=[None, -3.0, -0.21, -3.5], high=[None, 3.0, 0.21, 3.5])
        return {"CartPole-v1, seed's bins 0.0001 (sparse)": (lambda: Discretize(gym.make("CartPole-v1"), **sparse), None),
                "CartPole-v1, coarse bins 1x1x6x12": (lambda: Discretize(gym.make("CartPole-v1"), **coarse), None)}
    if env_name == "acrobot":
        sparse = dict(widths=SEED_WIDTH, sparse=True, max_states=n_episodes * 501)
        return {"Acrobot-v1, seed's bins 0.0001 (sparse)": (lambda: Discretize(gym.make("Acrobot-v1"), **sparse), None)}
    raise KeyError(env_name)


def _block_means(returns: np.ndarray) -> np.ndarray:
    n = len(returns) // BLOCK * BLOCK
    return returns[:n].reshape(-1, BLOCK).mean(axis=1) if n else np.array([returns.mean()])


def _runner(env_name: str):
    alpha, gamma, eps_mult, episodes = HYPERPARAMETERS[env_name]

    def run(seed: int, quick: bool) -> dict:
        n_episodes = QUICK_EPISODES[env_name] if quick else episodes
        out = {}
        for variant, (make_env, model) in _variants(env_name, n_episodes).items():
            env = make_env()
            # Epsilon: the seed's linear annealing from 1 to 0 over the first 1/eps_mult of the episodes
            epsilon = linear_schedule(1.0, 0.0, n_episodes / eps_mult)
            result = q_learning(env, alpha=alpha, gamma=gamma, epsilon=epsilon, n_episodes=n_episodes, seed=seed,
                                Q=uniform_initial_values(-1.0, 1.0))
            data = {"block_means": _block_means(result.episode_returns),
                    "last_100": float(result.episode_returns[-BLOCK:].mean()),
                    "steps": int(result.episode_lengths.sum()), "episodes": n_episodes}
            if isinstance(env, Discretize) and env.sparse:
                data["cells_visited"] = env.n_visited
            if model is not None:
                mdp = model()
                solution = value_iteration(mdp, gamma=1.0, theta=1e-10, in_place=False)
                value = start_value(mdp, result.policy, solution.policy)
                data["greedy_value"] = value if np.isfinite(value) else None  # None: loops from some start (JSON has no -inf)
                data["optimum"] = float(mdp.initial @ solution.V)
            out[variant] = data
        return out

    return run


def _summarizer(env_name: str):
    def summarize(runs: list[dict], quick: bool) -> dict:
        summary = {"seed_reported": SEED_REPORTED[env_name], "seeds": len(runs)}
        for variant in runs[0]:
            per_seed = [r[variant] for r in runs]
            best = [float(np.max(d["block_means"])) for d in per_seed]
            last = [d["last_100"] for d in per_seed]
            entry = {"max_100_episode_average": _mean_and_range(best), "last_100_episode_average": _mean_and_range(last),
                     "steps_per_run": int(np.mean([d["steps"] for d in per_seed]))}
            if "cells_visited" in per_seed[0]:
                cells = np.mean([d["cells_visited"] for d in per_seed])
                entry["cells_visited"] = int(cells)
                observations = np.mean([d["steps"] + d["episodes"] for d in per_seed])  # every step and reset
                entry["new_cell_share_of_observations"] = round(float(cells / observations), 4)
            if "greedy_value" in per_seed[0]:
                values = [-np.inf if d["greedy_value"] is None else d["greedy_value"] for d in per_seed]
                entry["greedy_policy_exact_value"] = _mean_and_range(values)
                entry["optimum"] = round(per_seed[0]["optimum"], 4)
            summary[variant] = entry
        return summary

    return summarize


def _mean_and_range(values: list[float]) -> str:
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{values.mean():.2f} (min {values.min():.2f}, max {values.max():.2f})"


def _plotter(env_name: str, title: str):
    reference = {"taxi": [(9.0, "seed: max above 9 (Taxi-v2)", "k"), (8.4633, "optimum, v2 map (8.46)", "tab:orange"),
                          (7.93, "optimum, Taxi-v4 (7.93)", "tab:blue")],
                 "mountaincar": [(-138.0, "seed: about -138", "k")]}.get(env_name, [])

    def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
        zoom = env_name == "taxi"
        fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(11 if zoom else 7.5, 4.2), squeeze=False)
        for i, ax in enumerate(axes[0]):
            colors = iter(["tab:blue", "tab:orange", "tab:green"])
            for variant in runs[0]:
                curves = np.array([r[variant]["block_means"] for r in runs])
                x = BLOCK * np.arange(1, curves.shape[1] + 1)
                color = next(colors)
                ax.plot(x, curves.mean(axis=0), color=color, lw=1.5,
                        label=variant + (f" (mean of {len(runs)} seeds; band: min-max)" if len(runs) > 1 else ""))
                if len(runs) > 1:
                    ax.fill_between(x, curves.min(axis=0), curves.max(axis=0), color=color, alpha=0.2)
            for y, label, color in reference:
                ax.axhline(y, color=color, ls=":", lw=1.2, label=label)
            ax.set_xlabel("Episodes")
            ax.set_ylabel(f"Average reward of each {BLOCK} episodes")
            if zoom and i == 1:
                ax.set_ylim(6.5, 9.5)
                ax.set_xlim(HYPERPARAMETERS["taxi"][3] // 5, None)
                ax.set_title("after epsilon reaches 0 (zoom)", fontsize=10)
            else:
                ax.set_title(title, fontsize=10)
                ax.legend(fontsize=8, loc="center right" if env_name == "cartpole" else "lower right")
        fig.tight_layout()
        return [save(fig, out_dir / f"{env_name}.png")]

    return plot


_TITLES = {
    "taxi": "Seed notebook: tabular Q-learning on Taxi (Taxi-v2 then, Taxi-v4 now)",
    "mountaincar": "Seed notebook: tabular Q-learning on MountainCar-v0, bins 0.1 x 0.01",
    "cartpole": "Seed notebook: tabular Q-learning on CartPole (v0 then, v1 now): the seed's bins and coarse ones",
    "acrobot": "Seed notebook: tabular Q-learning on Acrobot-v1, bins 0.0001",
}
_DEFAULT_SEEDS = {"taxi": 5, "mountaincar": 10, "cartpole": 1, "acrobot": 1}

for _env_name, _title in _TITLES.items():
    _alpha, _gamma, _eps_mult, _episodes = HYPERPARAMETERS[_env_name]
    register(Experiment(
        name=f"seed-qlearning-{_env_name}",
        title=_title,
        chapter=6,
        run=_runner(_env_name),
        summarize=_summarizer(_env_name),
        plot=_plotter(_env_name, _title),
        default_seeds=_DEFAULT_SEEDS[_env_name],
        description=(
            f"The seed notebook's QLearn on {_env_name}: alpha {_alpha}, gamma {_gamma:g}, epsilon from 1 to 0 "
            f"over the first {_episodes // _eps_mult} of {_episodes} episodes, Q uniform in (-1, 1); the curve of "
            f"100-episode averages, the seed's reported result ({SEED_REPORTED[_env_name]}) beside ours."
        ),
    ))
