"""Exercise 5.12: off-policy MC control on the two racetracks of Figure 5.5, checked against value iteration.

For each track, off-policy Monte Carlo control (§5.7, weighted importance sampling, the target
made epsilon-soft as the behaviour policy, epsilon = 0.1) learns from episodes of
:class:`sutton.models.RacetrackEnv` with the exercise's noise (both increments zero with
probability 0.1). Value iteration on the exact model (:func:`sutton.models.racetrack`) gives
the optimum. The checks: the learned greedy policy finishes from every start cell, and its
*exact* expected number of steps from the starting line (evaluated on the model, not sampled)
beside the optimal one. As the exercise asks, the figure shows trajectories of the learned
policy from several start cells with the noise turned off, beside those of the value-iteration
policy.

Settings, and why (measured on track 1; docs/chapter5.md has the numbers). Weighted importance
sampling keeps ``Q(s, a)`` at the weighted mean of the returns seen, so a few returns with
enormous weights fix an estimate for good, and the greedy target can then keep the car at rest
on the starting line forever (its stay-at-rest actions estimated from later, better returns).
Two things make the weights enormous, and both settings below remove one:

* a behaviour whose greedy part splits ties among tied actions: in a state still at ``Q_init``
  the target's action then has probability about 1/9 under b, and the walk multiplies ``W`` by 9
  at every such state. The package's behaviour is the target itself made epsilon-soft, so on the
  target's actions ``W`` grows by ``1 / (1 - epsilon + epsilon / 9)`` only;
* long episodes: ``W`` grows geometrically along a walk, so the early, long, poor episodes
  outweigh everything after them. A time limit of :data:`TIME_LIMIT` steps per episode (about
  3.4 times the optimal 11.8; a cut-off episode starts its walk from ``max_a Q(S_T, a)``, the
  box's rule for truncation) bounds the walks. ``Q_init`` is ``-TIME_LIMIT``, pessimistic: no
  untried action looks better than a tried one.

With either alone the greedy policy still waits forever at some start cell (20,000 to 200,000
episodes, seed 0; ``Q_init`` of -100 and -40; time limits of 40 and 80); with both it finishes from
every start cell in every seed tried, but not optimally: the excess falls slowly with more
episodes. Outside the exercise's rules, the episode-long walks of an optimistic ``Q_init = 0``
never find the finish (episodes grow to thousands of steps).

Evaluating the learned policy. Where Monte Carlo never saw a state its greedy action is
arbitrary, and may never end the episode; such states do not matter if the policy never
reaches them from the starting line. :func:`expected_steps` therefore finds the states the
policy reaches from the start, reports ``None`` if from one of them it can never finish, and
otherwise evaluates it exactly (acting optimally in the states it never reaches, which changes
no value it reaches).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sutton.dp import policy_evaluation, value_iteration
from sutton.experiments import Check, experiment
from sutton.experiments._plotting import save
from sutton.mc_off_policy import off_policy_mc_control
from sutton.mdp import TabularMDP
from sutton.models import RACETRACK_ACTIONS, RACETRACKS, RacetrackEnv, racetrack

N_EPISODES = 1_000_000
QUICK_EPISODES = 10_000
EPSILON = 0.1
TIME_LIMIT = 40  # steps per training episode (a cut-off episode bootstraps from max_a Q(S_T, a))
Q_INIT = -float(TIME_LIMIT)
TRAJECTORY_STEPS = 100  # a noise-free trajectory that has not finished by then is drawn as it is
BLOCK = 5_000  # episodes per point of the learning curve


def expected_steps(mdp: TabularMDP, actions: np.ndarray, fallback: np.ndarray) -> np.ndarray | None:
    """The exact expected number of steps to the finish of the deterministic policy ``actions``, per state.

    Only the states the policy reaches from the start distribution matter; if it can never
    finish from one of them, ``None``. Otherwise the policy is evaluated on the model, with the
    ``fallback`` actions (a policy that finishes from everywhere, e.g. the optimal one) in the
    states it never reaches; the values of the reached states are the policy's own, since from
    them it never leaves the reached set. The reward is -1 per step, so the steps are ``-V``.
    """
    reached = _reached(mdp, actions)
    if not _can_finish(mdp, actions)[reached].all():
        return None
    policy = np.where(reached, actions, fallback)
    V = policy_evaluation(mdp, policy, gamma=1.0, theta=1e-10, in_place=False).V
    return -V


def trajectory(env: RacetrackEnv, actions: np.ndarray, start_cell: tuple[int, int], steps: int) -> dict:
    """Drive the policy from a start cell at rest on a noise-free env, until it finishes, crashes or runs ``steps``.

    Returns the cells the car's moves end in (the start cell first; last, the finish cell or
    the off-track cell its path reached), the number of steps and how it ended.
    """
    S, _ = env.reset(options={"state": env.encode(*start_cell, 0, 0)})
    cells = [tuple(start_cell)]
    for t in range(1, steps + 1):
        S, _, terminated, _, info = env.step(int(actions[S]))
        cells.append(tuple(info["cell"]))
        if terminated or info["crashed"]:
            return {"cells": cells, "steps": t, "end": "finish" if terminated else "crash"}
    return {"cells": cells, "steps": steps, "end": "no finish"}


def _run_track(track: int, seed: int, n_episodes: int) -> dict:
    start = time.perf_counter()
    mdp = racetrack(track)
    model_seconds = time.perf_counter() - start
    start = time.perf_counter()
    optimum = value_iteration(mdp, gamma=1.0, in_place=False)
    vi_seconds = time.perf_counter() - start
    start = time.perf_counter()
    result = off_policy_mc_control(RacetrackEnv(track), gamma=1.0, n_episodes=n_episodes, epsilon=EPSILON,
                                   seed=seed, Q_init=Q_INIT, max_episode_steps=TIME_LIMIT)
    mc_seconds = time.perf_counter() - start
    learned = result.policy.argmax(axis=1)
    steps = expected_steps(mdp, learned, optimum.actions)
    starts = np.flatnonzero(mdp.initial > 0)
    quiet = RacetrackEnv(track, noise=0.0)
    quiet.reset(seed=seed)
    layout = RACETRACKS[track]
    shown = [layout.start_cells[i] for i in np.linspace(0, len(layout.start_cells) - 1, 6).round().astype(int)]
    lengths = result.episode_lengths
    return {
        "track": track,
        "states": mdp.n_states,
        "model_seconds": model_seconds,
        "value_iteration_seconds": vi_seconds,
        "value_iteration_sweeps": optimum.sweeps,
        "mc_seconds": mc_seconds,
        "episodes": n_episodes,
        "optimal_steps": float(-(mdp.initial @ optimum.V)),
        "learned_steps": None if steps is None else float(mdp.initial @ steps),
        "optimal_steps_by_start": (-optimum.V[starts]).tolist(),
        "learned_steps_by_start": None if steps is None else steps[starts].tolist(),
        "max_C": float(result.C.max()),
        "stuck_states": int((_reached(mdp, learned) & ~_can_finish(mdp, learned)).sum()),
        "start_cells_at_rest_for_good": [list(mdp.labels[s][:2]) for s in starts
                                         if all(d <= 0 for d in RACETRACK_ACTIONS[learned[s]])],
        "at_rest_estimates": [_estimates_at(mdp, result, optimum, s) for s in starts
                              if all(d <= 0 for d in RACETRACK_ACTIONS[learned[s]])],
        "learning_curve": lengths[: len(lengths) // BLOCK * BLOCK].reshape(-1, BLOCK).mean(axis=1).tolist(),
        "learned_trajectories": [trajectory(quiet, learned, cell, TRAJECTORY_STEPS) for cell in shown],
        "optimal_trajectories": [trajectory(quiet, optimum.actions, cell, TRAJECTORY_STEPS) for cell in shown],
    }


def summarize(runs: list[dict], quick: bool) -> dict:
    summary = {"run summarised and drawn": "seed 0" if len(runs) == 1 else f"the first of {len(runs)} seeds"}
    for data in runs[0]["tracks"]:
        name = f"track {data['track']}"
        learned = data["learned_steps"]
        summary[f"{name}: states of the exact model"] = data["states"]
        summary[f"{name}: seconds to build the model / value iteration ({data['value_iteration_sweeps']} sweeps)"] = (
            f"{data['model_seconds']:.2f} / {data['value_iteration_seconds']:.2f}")
        summary[f"{name}: optimal expected steps from the starting line (value iteration)"] = round(
            data["optimal_steps"], 3)
        summary[f"{name}: expected steps of the learned greedy policy (exact, on the model)"] = (
            "never finishes from some reached state" if learned is None else round(learned, 3))
        by_seed = [run["tracks"][data["track"] - 1]["learned_steps"] for run in runs]
        if len(runs) > 1:
            summary[f"{name}: the same, seeds 0 to {len(runs) - 1}"] = [
                "never finishes" if steps is None else round(steps, 3) for steps in by_seed]
        if learned is not None:
            summary[f"{name}: excess over the optimum"] = f"{learned - data['optimal_steps']:.3f} steps " \
                f"({100 * (learned / data['optimal_steps'] - 1):.1f}%)"
        summary[f"{name}: start cells where the learned greedy policy stays at rest for good"] = (
            data["start_cells_at_rest_for_good"])
        for row in data.get("at_rest_estimates", []):
            summary[f"{name}: at rest for good at {tuple(row['cell'])}: Q, C, q* of the greedy action that stays / "
                    f"of the optimal move {tuple(row['optimal_move'])}"] = (
                f"{row['stay'][0]:.2f}, {row['stay'][1]:.3g}, {row['stay'][2]:.2f} / "
                f"{row['move'][0]:.2f}, {row['move'][1]:.3g}, {row['move'][2]:.2f}")
        summary[f"{name}: largest importance-sampling weight sum C(s, a)"] = f"{data['max_C']:.3g}"
        finished = [t["steps"] for t in data["learned_trajectories"] if t["end"] == "finish"]
        summary[f"{name}: noise-free trajectories of the learned policy that finish"] = (
            f"{len(finished)} of {len(data['learned_trajectories'])}, steps {finished}")
        summary[f"{name}: noise-free steps of the optimal policy from the same cells"] = [
            t["steps"] if t["end"] == "finish" else None for t in data["optimal_trajectories"]]
        summary[f"{name}: seconds for {data['episodes']:,} episodes of off-policy MC control"] = round(
            data["mc_seconds"], 1)
        curve = data["learning_curve"]
        if curve:
            summary[f"{name}: mean episode length of the behaviour policy, last {BLOCK:,} episodes"] = round(
                curve[-1], 1)
    return summary


def checks(runs: list[dict], summary: dict) -> list[Check]:
    """The learned policy's exact expected steps against value iteration's, per track; the transcription's counts."""
    found = []
    for data in runs[0]["tracks"]:
        track, layout = data["track"], RACETRACKS[data["track"]]
        learned = data["learned_steps"]
        found.append(Check(
            f"track {track}: states that the greedy policies learned by off-policy MC control (seeds 0 to "
            f"{len(runs) - 1}) reach from the starting line and can never finish from (a car kept at rest, or a loop)",
            sum(run["tracks"][track - 1]["stuck_states"] for run in runs), 0,
            "exact: each policy's reachable states and their outcomes on the exact model", 0.0, "a count: exact"))
        found.append(Check(
            f"track {track}: expected steps from the starting line of the greedy policy learned by off-policy MC "
            f"control ({data['episodes']:,} episodes, seed {runs[0]['seed']}; infinite: it never finishes from some "
            "start cell)", math.inf if learned is None else learned, data["optimal_steps"],
            "exact: value iteration on the exact model, and the learned policy evaluated on the same model",
            1.0, "one step, the smallest difference the noise-free trajectories can show; no policy beats the "
            "optimum, so only the upper side can fail", "at most"))
        for what, cells, book in (("start", layout.start_cells, {1: 6, 2: 23}), ("finish", layout.finish_cells,
                                                                               {1: 6, 2: 9})):
            found.append(Check(f"track {track}: {what} cells of the transcribed Figure 5.5", len(cells), book[track],
                               "Figure 5.5 as two independent public transcriptions agree (module docstring)", 0.0,
                               "a count of cells: exact"))
    return found


def _draw_track(ax, data: dict, key: str, title: str) -> None:
    layout = RACETRACKS[data["track"]]
    image = np.where(layout.grid, 1.0, 0.0)
    for row, col in layout.start_cells:
        image[row, col] = 0.6
    for row, col in layout.finish_cells:
        image[row, col] = 0.3
    ax.imshow(image, cmap="gist_earth_r", vmin=-0.3, vmax=1.6, interpolation="nearest")
    ax.set_xticks(np.arange(-0.5, layout.shape[1]), minor=True)
    ax.set_yticks(np.arange(-0.5, layout.shape[0]), minor=True)
    ax.grid(which="minor", color="white", linewidth=0.4)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    colors = plt.cm.tab10(np.arange(10))
    for i, path in enumerate(data[key]):
        cells = np.array(path["cells"])
        ax.plot(cells[:, 1], cells[:, 0], "-o", color=colors[i], markersize=3, linewidth=1.2,
                label=f"from column {path['cells'][0][1]}: {path['steps']} steps ({path['end']})")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=2 if data["track"] == 2 else 1,
              frameon=False)
    ax.set_title(title, fontsize=9)


def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    tracks = runs[0]["tracks"]
    files = []
    for data in tracks:
        rows, cols = RACETRACKS[data["track"]].shape
        fig, axes = plt.subplots(1, 2, figsize=(2 * cols * 0.26 + 1, rows * 0.26 + 2.6))
        learned = data["learned_steps"]
        text = "never finishes from some start cell" if learned is None else f"{learned:.2f}"
        _draw_track(axes[0], data, "learned_trajectories",
                    f"off-policy MC control, {data['episodes']:,} episodes\nexpected steps with noise: {text}")
        _draw_track(axes[1], data, "optimal_trajectories",
                    f"value iteration on the exact model\nexpected steps with noise: {data['optimal_steps']:.2f}")
        fig.suptitle(f"Exercise 5.12, track {data['track']}: noise-free trajectories from six start cells\n"
                     "(dots: the cells the moves end in; start line at the bottom, finish line at the right)",
                     fontsize=10)
        fig.tight_layout()
        files.append(save(fig, out_dir / f"racetrack_{data['track']}_trajectories.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    for data in tracks:
        curve = np.array(data["learning_curve"])
        if len(curve):
            line, = ax.plot(BLOCK * np.arange(1, len(curve) + 1), curve,
                            label=f"track {data['track']}: behaviour policy")
            ax.axhline(data["optimal_steps"], color=line.get_color(), linestyle=":",
                       label=f"track {data['track']}: optimal expected steps")
    ax.set_yscale("log")
    ax.set_xlabel("episodes")
    ax.set_ylabel(f"mean episode length (blocks of {BLOCK:,})")
    ax.set_title(f"Off-policy MC control on the racetracks: episode lengths of the epsilon-soft behaviour "
                 f"(time limit {TIME_LIMIT})", fontsize=9)
    ax.legend(fontsize=7)
    files.append(save(fig, out_dir / "racetrack_learning.png"))
    return files


@experiment("book-5.12-racetrack", chapter=5, summarize=summarize, plot=plot, checks=checks, seeds=3)
def run(seed: int, quick: bool) -> dict:
    """Exercise 5.12: off-policy MC control on the racetracks of Figure 5.5, against value iteration

    Off-policy Monte Carlo control (weighted importance sampling, the target made epsilon-soft with epsilon = 0.1 as
    the behaviour, Q_init = -40, training episodes cut off after 40 steps) for 1,000,000 episodes on each track
    with the exercise's noise, seeds 0 to 2; the learned greedy policy's exact
    expected steps from the starting line beside value iteration's optimum on the exact model, and noise-free
    trajectories of both policies from several start cells.
    """
    n = QUICK_EPISODES if quick else N_EPISODES
    return {"seed": seed, "tracks": [_run_track(track, seed, n) for track in (1, 2)]}


# ---------------------------------------------------------------------------- plumbing
def _estimates_at(mdp: TabularMDP, result, optimum, s: int) -> dict:
    """At start cell ``s``: ``(Q, C, q*)`` of the learned greedy action and of the optimal move."""
    greedy, best = int(result.Q[s].argmax()), int(optimum.actions[s])
    return {"cell": list(mdp.labels[s][:2]), "optimal_move": list(RACETRACK_ACTIONS[best]),
            "stay": [float(result.Q[s, greedy]), float(result.C[s, greedy]), float(optimum.Q[s, greedy])],
            "move": [float(result.Q[s, best]), float(result.C[s, best]), float(optimum.Q[s, best])]}


def _reached(mdp: TabularMDP, actions: np.ndarray) -> np.ndarray:
    """The states the policy reaches from the start distribution (the model's continuing outcomes)."""
    successors = mdp.next_states[np.arange(mdp.n_states), actions]
    positive = mdp.next_probs[np.arange(mdp.n_states), actions] > 0
    reached = mdp.initial > 0
    frontier = np.flatnonzero(reached)
    while len(frontier):
        found = successors[frontier][positive[frontier]]
        frontier = np.unique(found[~reached[found]])
        reached[frontier] = True
    return reached


def _can_finish(mdp: TabularMDP, actions: np.ndarray) -> np.ndarray:
    """The states from which the policy ends the episode with positive probability."""
    rows = np.arange(mdp.n_states)
    can = (mdp.end_probs[rows, actions] > 0) | mdp.terminal
    successors, positive = mdp.next_states[rows, actions], mdp.next_probs[rows, actions] > 0
    while True:
        grown = can | (positive & can[successors]).any(axis=1)
        if (grown == can).all():
            return can
        can = grown
