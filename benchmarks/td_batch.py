"""Benchmark: the run-batched TD engine (sutton.td_batch) against the per-run loop of the boxes (sutton.td).

On cliff walking (epsilon 0.1, alpha 0.5, Q = 0), for Sarsa, Q-learning and Expected Sarsa, side
by side in one process, each number the median of the repeats:

* **per-run loop**: ``sutton.td.<method>(env, ..., seed=i)`` for several runs one after the
  other on one env built before the clock starts, the way an experiment without the engine runs
  them (the box seeds the env at its first reset, so a run's results are those of a fresh env;
  an earlier version built an env per run inside the timing, which cost the loop about a sixth
  of its rate and flattered the ratio);
* **engine**: ``sutton.td_batch.<method>_runs(mdp, R, ...)`` with R runs stepped together, for
  the batch sizes Figure 6.3 uses (50,000 interim runs step 8,192 at a time, each finished run's
  row taken by the next run; 100 asymptotic runs, ten step sizes of ten runs, in one batch);
* **Figure 6.3's asymptotic batch**: the engine on ten runs of each step size 0.1 .. 1.0 together,
  1,000 episodes (the full figure runs 100,000): Sarsa's runs with alpha = 1 have long episodes and
  go on nearly alone, the case the engine finishes one run at a time in plain Python.

* **floor** (``--floor``): what a Sarsa step of 8,192 runs on cliff walking costs with nothing
  but the box's own operations, written out for this model alone: the same numpy calls for the
  move, the row of Q, the epsilon-greedy choice with the tie rule, the update and the patch where
  S' = S, but the uniforms drawn before the clock starts and no episode records, so it bounds
  what the engine can reach with numpy.

A run-step is one step of one run (one update). Rates are run-steps per CPU second
(``time.process_time``: the other processes of a shared machine do not count). The issue's
target: the engine at >= 20x the per-run loop. Compare ratios from one run of this script only
(the machine's speed moves by a tenth from hour to hour); each repeat times the loop and then at
once the engine's largest batch, and the ratio is the median over the repeats of those two
neighbours' ratio.
docs/chapter6.md has the last measurement and where a step's time goes.

Run: ``python benchmarks/td_batch.py [--repeats 3] [--quick] [--floor]``.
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


def floor_rate(n_rows: int = 8192, n_steps: int = 3000) -> float:
    """Run-steps per CPU second of the bare Sarsa step on cliff walking (module docstring), ``n_steps`` steps."""
    model, tie = td_batch._Model.of(cliff_walking(), "floor"), td_batch._tie_tables(4)
    next_state, reward, terminated = (table.reshape(-1) for table in (model.next_state, model.reward, model.terminated))
    n_S, n_A = model.n_states, model.n_actions
    uniforms = np.random.default_rng(0).random((n_steps, n_rows))
    Q = np.zeros((n_rows * n_S, n_A))
    offset, row_start = np.arange(n_rows) * n_S, np.arange(n_rows) * n_A
    S, A, old = np.full(n_rows, model.start), np.zeros(n_rows, dtype=np.intp), np.zeros(n_rows)
    start = time.process_time()
    for u in uniforms:
        SA = S * n_A + A
        cell = offset * n_A + SA
        S_next, R, ended = next_state.take(SA), reward.take(SA), terminated.take(SA).nonzero()[0]
        S_next[ended] = model.start
        q = Q.take(offset + S_next, axis=0)
        best = np.maximum(np.maximum(q[:, 0], q[:, 1]), np.maximum(q[:, 2], q[:, 3]))
        code = ((q.reshape(-1) == best.repeat(n_A)).view(np.uint32) * tie.magic >> tie.shift).astype(np.intp)
        A_next, tied = tie.first.take(code), tie.multi.take(code).nonzero()[0]
        n = tie.count.take(code[tied])
        A_next[tied] = tie.kth.take(code[tied] * 4 + np.minimum(((u[tied] - EPSILON) / (1 - EPSILON) * n)
                                                                .astype(np.intp), n - 1))
        explore = (u < EPSILON).nonzero()[0]
        A_next[explore] = np.minimum((u[explore] / EPSILON * n_A).astype(np.intp), n_A - 1)
        value = q.reshape(-1).take(row_start + A_next)
        target = R + value
        target[ended] = R[ended]
        target -= old
        target *= ALPHA
        target += old
        Q.reshape(-1)[cell] = target
        same = (S_next == S).nonzero()[0]
        q.reshape(-1)[row_start[same] + A[same]] = target[same]
        value[same] = q.reshape(-1).take(row_start[same] + A_next[same])
        S, A, old = S_next, A_next, value
    return n_rows * n_steps / (time.process_time() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer runs (a smoke test)")
    parser.add_argument("--floor", action="store_true", help="also the bare Sarsa step's rate (module docstring)")
    args = parser.parse_args()
    loop_runs, batches, asymptotic = (5, (100, 1000), 50) if args.quick else (20, (100, 8192, 50_000), 1000)
    print(f"cliff walking, epsilon {EPSILON}, alpha {ALPHA}, {EPISODES} episodes per run; "
          f"run-steps per CPU second, median of {args.repeats}")
    header = f"{'method':16s} {'per-run loop':>14s}" + "".join(f" {f'engine, R={R:,}':>18s}" for R in batches)
    print(header + f" {'Figure 6.3 asympt.':>18s}   ratio (largest R / loop)")
    for method in METHODS:
        # Each repeat times the loop and at once the largest batch, so that a ratio compares neighbours in time.
        repeats = np.array([[loop_rate(method, loop_runs), *(engine_rate(method, R) for R in batches[::-1]),
                             figure_6_3_rate(method, asymptotic)] for _ in range(args.repeats)])
        loop, *engine, figure = np.median(repeats, axis=0)
        engine = engine[::-1]
        ratio = np.median(repeats[:, 1] / repeats[:, 0])
        print(f"{method:16s} {loop:14,.0f}" + "".join(f" {rate:18,.0f}" for rate in engine)
              + f" {figure:18,.0f}   {ratio:.1f}x")
        if args.floor and method == "sarsa":
            floor = np.median([floor_rate(n_steps=300 if args.quick else 3000) for _ in range(args.repeats)])
            print(f"{'  Sarsa floor':16s} {'':14s} {'':18s} {floor:18,.0f}   ({floor / loop:.1f}x the loop: the bare "
                  "step, 8,192 runs, no uniforms drawn, no records)")


if __name__ == "__main__":
    main()
