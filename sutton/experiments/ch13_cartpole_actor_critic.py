"""CartPole-v1 with the actor-critics of §13.5, linear and neural, beside REINFORCE and the seed notebook.

The boxes (:func:`sutton.actor_critic.one_step_actor_critic`, :func:`~sutton.actor_critic.actor_critic_traces`)
exactly as written: after every step the TD error ``delta = R + gamma v(S', w) - v(S, w)`` moves
the critic and the actor, the actor by ``I delta grad ln pi`` with ``I = gamma^t``; a time-limit
cut (CartPole-v1 stops at 500 steps) bootstraps, a fall does not. Three agents, 5 seeds each:

* linear, one-step and with traces (lambda_theta = lambda_w = 0.9): the actor is the seed
  notebook's general linear policy (``x(s, a) = a [s, 1]``, :func:`sutton.features.general_features`,
  theta = 0), the policy of its linear REINFORCE agent; the critic is linear in ``[s, s^2, 1]``
  (:func:`sutton.features.state_features` with ``quadratic=True``, w = 0);
* neural, one-step: a softmax MLP actor and an MLP critic, one hidden layer of 16 tanh units
  each (the width of the tuned neural REINFORCE of ``seed-pg-nn``), trained by the box's plain SGD.

The observations are scaled (:data:`OBSERVATION_SCALE`) before either agent sees them.

"Solved" is the seed notebook's criterion, computed by the same function as the REINFORCE
experiments (:func:`sutton.experiments.seed_pg.solved_episode`, through its ``returns_record``):
the first episode of the first 100 consecutive episodes with a return of at least 475. Every
seed trains for all its episodes (none stops when solved). REINFORCE is not rerun: its numbers
and curves are read from the committed results of ``seed-pg-linear`` and ``seed-pg-nn``
(docs/figures), seeds 0-4 as here.

How the settings were chosen: :data:`TUNING_NOTES` (also in the summary and on the page).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from sutton.actor_critic import actor_critic_traces, one_step_actor_critic
from sutton.approximation import LinearValue, MLPValue, SoftmaxLinearPolicy, SoftmaxMLPPolicy
from sutton.experiments import episode_progress, experiment, load_output
from sutton.experiments._checks import Check
from sutton.experiments._plotting import save
from sutton.experiments.seed_pg import (
    CURVE_STEP,
    SEED_SOLVED_LINEAR,
    SEED_SOLVED_NN,
    TUNED_LINEAR_LABEL,
    TUNED_NN_LABEL,
    curve_panel,
    returns_record,
    spread,
)
from sutton.features import general_features, state_features


@dataclass(frozen=True)
class Setting:
    """One actor-critic agent: the kind of approximator, the box's step sizes and gamma, the episodes per seed."""

    network: bool
    alpha_theta: float
    alpha_w: float
    gamma: float
    n_episodes: int
    seed_number: int  # the seed notebook's episodes to solve for the same kind of agent
    seed_said: str
    lam: float | None = None  # lambda_theta = lambda_w of the traces box; None: the one-step box


#: The agents, by label (the keys of each seed's data).
LINEAR_ONE_STEP, LINEAR_TRACES, NEURAL_ONE_STEP = ("linear one-step actor-critic",
                                                   "linear actor-critic with traces (lambda 0.9)",
                                                   "neural one-step actor-critic (16 tanh)")
_SEED_LINEAR = "its best linear model (REINFORCE, batches of 100)"
SETTINGS = {
    LINEAR_ONE_STEP: Setting(False, 0.1, 0.3, 0.995, 1500, SEED_SOLVED_LINEAR, _SEED_LINEAR),
    LINEAR_TRACES: Setting(False, 0.1, 0.1, 0.99, 1500, SEED_SOLVED_LINEAR, _SEED_LINEAR, lam=0.9),
    NEURAL_ONE_STEP: Setting(True, 0.003, 0.003, 0.99, 1000, SEED_SOLVED_NN,
                             "its Keras network 'complex' (REINFORCE, 5-5 ReLU)"),
}
COLORS = {LINEAR_ONE_STEP: "tab:blue", LINEAR_TRACES: "tab:green", NEURAL_ONE_STEP: "tab:blue"}
QUICK_EPISODES = 10
#: Observations are divided by these: the cart position and pole angle where an episode ends (2.4, 0.21 rad)
#: and velocities of the size they reach (3, 3.5). Unscaled, the angle's features are 10 times smaller than
#: the velocities', and a critic with one step size learns the angle's part (the one that matters) last.
OBSERVATION_SCALE = np.array([2.4, 3.0, 0.21, 3.5])
HIDDEN = (16,)
#: The REINFORCE runs drawn and tabulated beside ours: (experiment, key of its runs, label, which panel).
REINFORCE = (
    ("seed-pg-linear", "CartPole-v1 simple", "REINFORCE, the seed's linear agent", False),
    ("seed-pg-linear", TUNED_LINEAR_LABEL, "REINFORCE, tuned linear (batches of 20)", False),
    ("seed-pg-nn", "CartPole-v1 complex", "REINFORCE, the seed's network 'complex' (5-5 ReLU)", True),
    ("seed-pg-nn", TUNED_NN_LABEL, "REINFORCE, tuned neural (16 tanh, Adam)", True),
)
#: What was tried before SETTINGS were chosen (one seed, 1000-1500 episodes a setting, then 2-3 seeds).
TUNING_NOTES = (
    "Unscaled observations, linear: a critic on [s, 1] collapsed to a fixed action (about 10 steps) or stayed "
    "below 70 for every alpha_theta 0.001-0.1 and alpha_w 0.001-0.1; on [s, s^2, 1] (alpha_theta 0.01-0.1, "
    "alpha_w 0.0003-0.003, gamma 0.99 and 0.995) most settings stuck near 70-80 steps: the learned critic "
    "weighted the pole angle's square little (the angle is below 0.21 rad, so its square is below 0.044) and "
    "the actor learned to keep the cart still instead of the pole up. Scaling the observations removed that. "
    "Scaled, one-step, gamma 0.99: alpha_theta 0.003-1 x alpha_w 0.003-0.3; the best (0.1, 0.3) rose to "
    "410-450 in 1000-1500 episodes on 3 seeds but solved in none; gamma 0.995 (I = gamma^t decays half as fast, so "
    "late steps still teach) solved in 2 of 3 (0.1, 0.3; 0.1, 0.1 and 0.3, 0.3 solved seed 0 and then fell "
    "back). Traces, lambda 0.9: (0.1, 0.1) at gamma 0.99 solved 3 of 3 seeds; (0.03, 0.03) and (0.03, 0.1) "
    "did not, and at gamma 0.995 (0.1, 0.1) collapsed on one seed of two. A tile-coded critic (8 tilings "
    "of 4^4 tiles, clipped states) learned steadily but slowly (250-300 at 1000 episodes, unscaled). "
    "Neural: (0.003, 0.003) at gamma 0.99 solved seed 0 unscaled (episode 691) and seeds 0 and 1 scaled (293, "
    "230); (0.01, 0.01) was not finished."
)


def scaled_cartpole() -> gym.Env:
    """CartPole-v1 with each observation divided by :data:`OBSERVATION_SCALE` (so every component is of order 1)."""
    env = gym.make("CartPole-v1")
    space = env.observation_space
    scaled = gym.spaces.Box(space.low / OBSERVATION_SCALE, space.high / OBSERVATION_SCALE, dtype=np.float64)
    return gym.wrappers.TransformObservation(env, lambda s: s / OBSERVATION_SCALE, scaled)


def _agent(setting: Setting, seed: int):
    """The actor and critic of ``setting``: parameters 0 (linear), or the networks' initial weights drawn from
    ``default_rng([seed, 1])`` (actor) and ``[seed, 2]`` (critic)."""
    if setting.network:
        policy = SoftmaxMLPPolicy(4, 2, hidden=HIDDEN, activation="tanh", seed=np.random.default_rng([seed, 1]))
        return policy, MLPValue(4, hidden=HIDDEN, activation="tanh", seed=np.random.default_rng([seed, 2]))
    return SoftmaxLinearPolicy(general_features(4, 2)), LinearValue(state_features(4, quadratic=True))


# ---------------------------------------------------------------------------- REINFORCE, read from its results
def reinforce_runs(figures: Path | None = None) -> dict[str, list[dict]]:
    """REINFORCE's per-seed records (``curve``, ``last100``, ``solved``) by label, from the committed results.

    Read from ``figures`` (default: the repository's docs/figures); a label whose experiment has
    no saved results there is left out.
    """
    if figures is None:
        from sutton.cli import COMMITTED as figures  # the committed results (imported here: the CLI imports us)
    found: dict[str, list[dict]] = {}
    for name, key, label, _ in REINFORCE:
        if (Path(figures) / name / "results.json").exists():
            _, runs = load_output(name, figures)
            found[label] = [r[key] for r in runs]
    return found


def _solved(items: list[dict]) -> list:
    return [None if i["solved"] is None else int(i["solved"]) for i in items]


def _line(items: list[dict]) -> str:
    solved = _solved(items)
    per_seed = " ".join("-" if s is None else str(s) for s in solved)
    return (f"solved at episode {spread(solved)} (per seed: {per_seed}); "
            f"last-100 mean return {spread([float(i['last100']) for i in items], '{:.1f}')}")


def summarize(runs: list[dict], quick: bool) -> dict:
    summary = {"criterion": "the first episode of the first 100 consecutive episodes with a return >= 475 "
                            "(the seed notebook's get_streak); '-': never within the run"}
    for label, setting in SETTINGS.items():
        episodes = len(runs[0][label]["curve"]) * CURVE_STEP
        summary[label] = (f"{_line([r[label] for r in runs])}; {episodes} episodes per seed, alpha_theta "
                          f"{setting.alpha_theta}, alpha_w {setting.alpha_w}, gamma {setting.gamma} "
                          f"|| the seed notebook: {setting.seed_number}, {setting.seed_said}")
    for label, items in reinforce_runs().items():
        summary[label] = f"{_line(items)} (committed results, not rerun)"
    summary["tuning"] = TUNING_NOTES
    return summary


def _median_episodes(items: list[dict]) -> float:
    """The median over seeds of the episode solved at, a seed that never solved counting as infinitely many."""
    return float(np.median([np.inf if s is None else s for s in _solved(items)]))


def checks(runs: list[dict], summary: dict) -> list[Check]:
    """Each agent's median episodes to solve against the seed notebook's one run ("at most"); the rest unreferenced."""
    found = []
    for label, setting in SETTINGS.items():
        items = [r[label] for r in runs]
        found.append(Check(
            f"{label}: episode that starts the first 100-episode streak at >= 475, median of {len(runs)} seeds",
            _median_episodes(items), float(setting.seed_number),
            f"the seed notebook's one run of {setting.seed_said}", 0.0,
            "no allowance: the claim is that the median of our seeds solves no later than the seed's reported run "
            "(a seed that never solved counts as infinitely many episodes)", relation="at most"))
        solved = sum(s is not None for s in _solved(items))
        none = "none: the seed notebook reported one run's episodes to solve only"
        found.append(Check(f"{label}: seeds that solved it, of {len(runs)}", solved, source=none))
        found.append(Check(f"{label}: mean return of the last 100 episodes, median of {len(runs)} seeds",
                           float(np.median([i["last100"] for i in items])), source=none))
    return found


# ---------------------------------------------------------------------------- the figure
REINFORCE_COLORS = ("crimson", "orange")


def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    reinforce = reinforce_runs()
    fig = plt.figure(figsize=(13, 9.5))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.25, 1])
    curves = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    for ax, network, seed_number in ((curves[0], False, SEED_SOLVED_LINEAR), (curves[1], True, SEED_SOLVED_NN)):
        for label in [label for label, s in SETTINGS.items() if s.network == network]:
            curve_panel(ax, runs, label, label, COLORS[label])
        theirs = [label for _, _, label, net in REINFORCE if net == network and label in reinforce]
        for label, color in zip(theirs, REINFORCE_COLORS):
            curve_panel(ax, [{label: item} for item in reinforce[label]], label, label, color)
            ax.lines[-1].set_linestyle("--")
        ax.axhline(475, color="gray", ls="--", lw=1)
        ax.axvline(seed_number, color="gray", ls=":", lw=1)
        ax.text(seed_number, 250, f" the seed\n solved at\n {seed_number}", fontsize=8, color="gray")
        ax.set_xlim(0, 3000)
        ax.set_ylim(0, 510)
        ax.set_xlabel("episode")
        ax.set_ylabel("return (trailing 100-episode mean)")
        ax.set_title(f"CartPole-v1, {'neural' if network else 'linear'} agents", fontsize=10)
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    _solved_panel(fig.add_subplot(grid[1, :]), runs, reinforce)
    fig.suptitle("Actor-critic (solid) against REINFORCE (dashed, the committed seed-pg results): the median over "
                 f"{len(runs)} seeds of each seed's\ntrailing 100-episode mean return, band: their min-max; every "
                 "seed trains for all its episodes; x cut at 3000 episodes", fontsize=10)
    fig.tight_layout()
    return [save(fig, out_dir / "cartpole_actor_critic.png")]


def _solved_panel(ax, runs: list[dict], reinforce: dict[str, list[dict]]) -> None:
    """Episodes to solve, one row per agent, one dot per seed; an unsolved seed as a cross at the right edge."""
    rows = [(label, [r[label] for r in runs], COLORS[label]) for label in SETTINGS]
    rows += [(label, items, "gray") for label, items in reinforce.items()]
    right = max([s for _, items, _ in rows for s in _solved(items) if s is not None] + [SEED_SOLVED_LINEAR]) * 1.08
    for y, (_, items, color) in enumerate(rows):
        solved = _solved(items)
        xs = [s for s in solved if s is not None]
        ax.plot(xs, [y] * len(xs), "o", color=color, ms=5, alpha=0.8)
        misses = len(solved) - len(xs)
        if misses:
            ax.plot([right], [y], "x", color=color, ms=7)
            ax.text(right, y - 0.15, f" {misses} of {len(solved)}", fontsize=8, color=color, va="bottom")
        if xs:
            ax.plot([np.median(xs)] * 2, [y - 0.3, y + 0.3], color=color, lw=2)
    for number, name in ((SEED_SOLVED_LINEAR, "the seed's linear agent"), (SEED_SOLVED_NN, "the seed's network")):
        ax.axvline(number, color="black", ls=":", lw=1)
        ax.text(number, -0.6, f" {name}: {number}", fontsize=8, va="bottom")
    ax.set_yticks(range(len(rows)), [label for label, _, _ in rows], fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -1.0)
    ax.set_xlim(0, right * 1.06)
    ax.set_xlabel("episode that starts the first 100 consecutive returns >= 475")
    ax.set_title("Episodes to solve, one dot per seed (bar: the median of the seeds that solved; x: a seed that never "
                 "did, within its episodes)", fontsize=10)


@experiment("cartpole-actor-critic", chapter=13, summarize=summarize, plot=plot, seeds=5, checks=checks)
def run(seed: int, quick: bool) -> dict:
    """CartPole-v1: actor-critic (§13.5), linear and neural, episodes to solve beside REINFORCE's and the seed's

    The one-step actor-critic box and the traces box (lambda 0.9) with a linear actor (the
    seed's general linear policy) and critic (on [s, s^2, 1]), and the one-step box with 16-tanh
    MLPs, on CartPole-v1 with scaled observations; 5 seeds; the episode that starts the first
    100 consecutive returns >= 475, beside REINFORCE's (committed seed-pg results) and the seed
    notebook's 2398 (linear) and 1601 (neural).
    """
    out = {}
    for label, setting in SETTINGS.items():
        n_episodes = QUICK_EPISODES if quick else setting.n_episodes
        policy, value = _agent(setting, seed)
        env = episode_progress(scaled_cartpole(), n_episodes, f"seed {seed} {label}")
        s = setting
        if s.lam is None:
            result = one_step_actor_critic(env, policy, value, s.alpha_theta, s.alpha_w, s.gamma, n_episodes, seed=seed)
        else:
            result = actor_critic_traces(env, policy, value, s.alpha_theta, s.alpha_w, s.lam, s.lam, s.gamma,
                                         n_episodes, seed=seed)
        out[label] = returns_record(result.episode_returns, cartpole=True)
    return out
