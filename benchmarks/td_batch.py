"""Benchmark: the run-batched TD engine (sutton.td_batch) against the per-run loop of the boxes (sutton.td).

On cliff walking (epsilon 0.1, alpha 0.5, Q = 0), for Sarsa, Q-learning and Expected Sarsa, side
by side in one process, each number the median of the repeats:

* **per-run loop**: ``sutton.td.<method>(env, ..., seed=i)`` for several runs one after the
  other on one env built before the clock starts, the way an experiment without the engine runs
  them (the box seeds the env at its first reset, so a run's results are those of a fresh env;
  an earlier version built an env per run inside the timing, which cost the loop about a sixth
  of its rate and flattered the ratio);
* **engine**: ``sutton.td_batch.<method>_runs(mdp, R, ...)`` with R runs stepped together, for
  the batch sizes Figure 6.3 uses (50,000 interim runs are cut into 7 chunks of 7,143 inside;
  100 asymptotic runs, ten step sizes of ten runs, in one batch);
* **Figure 6.3's asymptotic batch**: the engine on ten runs of each step size 0.1 .. 1.0 together,
  1,000 episodes (the full figure runs 100,000): Sarsa's runs with alpha = 1 have long episodes and
  go on nearly alone, the case the engine finishes one run at a time in plain Python.

A run-step is one step of one run (one update). Rates are run-steps per CPU second
(``time.process_time``: the other processes of a shared machine do not count). The issue's
target: the engine at >= 20x the per-run loop. Compare ratios from one run of this script only
(the machine's speed moves by a tenth from hour to hour); docs/chapter6.md has the last
measurement and where a step's time goes.

Run: ``python benchmarks/td_batch.py [--repeats 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sutton import td, td_batch
from sutton.models import cliff_walking

ALPHA, EPSILON, EPISODES = 0.5, 0.1, 100
METHODS = ("sarsa", "q_learning", "expected_sarsa")


def loop_rate(method: str, n_runs: int) -> float:
    """Run-steps per CPU second of the box, ``n_runs`` runs one after the other on one env."""
    env = cliff_walking().to_env()
    box = getattr(td, method)
    start, steps = time.process_time(), 0
    for seed in range(n_runs):
        steps += int(box(env, alpha=ALPHA, epsilon=EPSILON, n_episodes=EPISODES, seed=seed).episode_lengths.sum())
    return steps / (time.process_time() - start)


def engine_rate(method: str, n_runs: int, n_episodes: int = EPISODES, alpha: float | np.ndarray = ALPHA) -> float:
    """Run-steps per CPU second of the engine with ``n_runs`` runs together."""
    mdp = cliff_walking()
    runs = getattr(td_batch, f"{method}_runs")
    start = time.process_time()
    steps = int(runs(mdp, n_runs, alpha=alpha, epsilon=EPSILON, n_episodes=n_episodes, seed=0).episode_lengths.sum())
    return steps / (time.process_time() - start)


def figure_6_3_rate(method: str, n_episodes: int) -> float:
    """Run-steps per CPU second of the engine on Figure 6.3's asymptotic batch (ten runs per step size)."""
    alphas = np.repeat(np.arange(1, 11) / 10, 10)
    return engine_rate(method, alphas.size, n_episodes, alphas)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer runs (a smoke test)")
    args = parser.parse_args()
    loop_runs, batches, asymptotic = (5, (100, 1000), 50) if args.quick else (20, (100, 8192, 50_000), 1000)
    print(f"cliff walking, epsilon {EPSILON}, alpha {ALPHA}, {EPISODES} episodes per run; "
          f"run-steps per CPU second, median of {args.repeats}")
    header = f"{'method':16s} {'per-run loop':>14s}" + "".join(f" {f'engine, R={R:,}':>18s}" for R in batches)
    print(header + f" {'Figure 6.3 asympt.':>18s}   ratio (largest R / loop)")
    for method in METHODS:
        loop = np.median([loop_rate(method, loop_runs) for _ in range(args.repeats)])
        engine = [np.median([engine_rate(method, R) for _ in range(args.repeats)]) for R in batches]
        figure = np.median([figure_6_3_rate(method, asymptotic) for _ in range(args.repeats)])
        print(f"{method:16s} {loop:14,.0f}" + "".join(f" {rate:18,.0f}" for rate in engine)
              + f" {figure:18,.0f}   {engine[-1] / loop:.1f}x")


if __name__ == "__main__":
    main()
