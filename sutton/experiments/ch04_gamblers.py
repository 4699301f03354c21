"""Figure 4.3: value iteration on the gambler's problem (Example 4.3, p_h = 0.4).

Top: the value estimates after sweeps 1, 2, 3 and 32 and the final value function. Bottom:
the final policy (the stake in each state).

Why the policy looks spiky: the gambler's problem has many optimal policies, because many
stakes tie for the best value in many states. The figure's policy is what one gets when
stakes whose values are within a small tolerance of the best count as tied and the smallest
of them is chosen. With exact ties broken otherwise (say, the largest stake) the policy looks
different yet is just as optimal.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sutton.dp import q_from_v, value_iteration
from sutton.experiments import Experiment, register
from sutton.experiments._plotting import save
from sutton.models import gamblers_problem

P_HEADS = 0.4
SWEEPS_SHOWN = (1, 2, 3, 32)
THETA = 1e-12
TIE_TOLERANCE = 1e-9  # stakes this close to the best count as optimal; the smallest one is drawn


def near_optimal_stakes(mdp, V: np.ndarray, tolerance: float = TIE_TOLERANCE) -> np.ndarray:
    """Mask (capital 1..99, stake index): stakes whose value is within ``tolerance`` of the best."""
    Q = q_from_v(mdp, V, 1.0)
    return (Q >= Q.max(axis=1, keepdims=True) - tolerance)[1:-1]


def run(seed: int, quick: bool) -> dict:
    mdp = gamblers_problem(P_HEADS)
    # Two-array sweeps: the figure's "sweep 32" exists only there (in-place sweeps converge in 22).
    result = value_iteration(mdp, gamma=1.0, theta=THETA, in_place=False, record_history=True)
    in_place = value_iteration(mdp, gamma=1.0, theta=THETA, in_place=True)
    shown = {str(k): result.history[k] for k in SWEEPS_SHOWN if k < len(result.history)}
    near_best = near_optimal_stakes(mdp, result.V)
    return {
        "values": shown,
        "final_values": result.V,
        "sweeps": result.sweeps,
        "sweeps_in_place": in_place.sweeps,
        "stakes": np.argmax(near_best, axis=1) + 1,  # the smallest near-best stake (action a stakes a + 1)
        "number_of_optimal_stakes": near_best.sum(axis=1),
    }


def summarize(runs: list[dict], quick: bool) -> dict:
    data = runs[0]
    V, stakes = np.asarray(data["final_values"]), np.asarray(data["stakes"])
    return {
        "sweeps to theta=1e-12 (two-array, in-place)": f"{data['sweeps']}, {data['sweeps_in_place']}",
        "v*(25), v*(50), v*(75)": f"{V[25]:.6f}, {V[50]:.6f}, {V[75]:.6f} (bold play: 0.16, 0.4, 0.64)",
        "stake at capital 25, 50, 75": f"{stakes[24]}, {stakes[49]}, {stakes[74]}",
        "states with more than one optimal stake": int(np.sum(np.asarray(data["number_of_optimal_stakes"]) > 1)),
    }


def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    data = runs[0]
    capital = np.arange(1, 100)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 8))
    for k, V in data["values"].items():
        top.plot(capital, np.asarray(V)[1:-1], lw=1, label=f"sweep {k}")
    top.plot(capital, np.asarray(data["final_values"])[1:-1], lw=1.5, color="black", label="final value function")
    top.set(xlabel="Capital", ylabel="Value estimates", title="Figure 4.3: gambler's problem, $p_h$ = 0.4")
    top.legend(fontsize=8)
    bottom.step(capital, data["stakes"], where="mid", color="black")
    bottom.set(xlabel="Capital", ylabel="Final policy (stake)",
               title=f"smallest stake within {TIE_TOLERANCE:g} of the best")
    fig.tight_layout()
    return [save(fig, out_dir / "figure_4_3.png")]


register(Experiment(
    name="book-4.3-gamblers-problem",
    title="Figure 4.3: value iteration on the gambler's problem",
    chapter=4,
    run=run,
    summarize=summarize,
    plot=plot,
    description="Value estimates over sweeps of in-place value iteration and the final policy "
                "(smallest near-optimal stake) for p_h = 0.4.",
))
