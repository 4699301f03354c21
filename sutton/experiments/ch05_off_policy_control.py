"""§5.7: off-policy MC control on Blackjack, against the exact optimal policy of Figure 5.2.

:func:`sutton.mc_off_policy.off_policy_mc_control` learns the greedy target policy from episodes
of the target made epsilon-soft (weighted importance sampling). We run it on the exact
Blackjack model's env and compare its policy with the optimal one from value iteration on the
model: the states where they differ, whether those are near-ties, and the exact value of the
learned policy (policy evaluation on the model), per state and per game. A shorter run on
gymnasium's own ``Blackjack-v1`` (``sab=True``, behind
:class:`sutton.wrappers.BlackjackObservation`) is reported beside it.

Near-tie. A state where the learned policy takes the other action is a *near-tie* when the exact
gap ``|q*(s, stick) - q*(s, hit)|`` is within :data:`Z` ``sqrt(1 / C(s, stick) + 1 / C(s, hit))``.
Every return lies in [-1, 1] (standard deviation at most 1), and ``sqrt(1 / C)`` is the standard
error of a mean of ``C`` such returns of weight 1. The weights are ``W >= 1`` (products of
``1 / b``), and unequal weights make the effective number of returns ``C^2 / sum W^2`` smaller
than ``C``, so ``sqrt(1 / C)`` understates the true standard error: the rule is strict, and a
state it does not call a near-tie may still be one. ``Z = 3.5`` is the one-sided normal quantile
of a 5% chance spread over the 210 decision states (Bonferroni: ``Phi^-1(1 - 0.05 / 210) = 3.49``).
An earlier rule with 2 in its place ignored that 210 states are compared; seed 0 of the current
behaviour policy has one state at 2.5 units (seeds 1 to 3 none beyond 2). The game value is
``sum_s initial(s) v(s)``; the summary gives its loss against the optimum.

Off-policy control learns slowly about the early steps of an episode: only the tail of an
episode after the last exploratory action teaches anything (§5.7), so the rarer usable-ace
states near 18 take millions of episodes.
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from sutton.dp import policy_evaluation, q_from_v, value_iteration
from sutton.experiments import Check, experiment
from sutton.experiments._plotting import save
from sutton.experiments.ch05_blackjack_es import _policy_map
from sutton.mc_off_policy import off_policy_mc_control
from sutton.models import blackjack, blackjack_grid
from sutton.wrappers import BlackjackObservation

EPSILON = 0.2
N_EPISODES, QUICK_EPISODES = 5_000_000, 200_000
N_GYMNASIUM, QUICK_GYMNASIUM = 200_000, 10_000
DECISIONS = slice(0, 210)  # the 200 book states and the 10 naturals (210 is terminal)
Z = 3.5  # near-tie: |q* gap| <= Z sqrt(1/C(s, stick) + 1/C(s, hit)) (module docstring)


def differences(actions: np.ndarray, C: np.ndarray, q_star: np.ndarray, optimal: np.ndarray) -> list[dict]:
    """The decision states where ``actions`` and the optimal actions differ, with their gaps and noise bounds."""
    labels = blackjack().labels
    rows = []
    for s in np.flatnonzero(actions[DECISIONS] != optimal[DECISIONS]):
        gap = abs(q_star[s, 0] - q_star[s, 1])
        noise = Z * np.sqrt(1 / max(C[s, 0], 1.0) + 1 / max(C[s, 1], 1.0))
        rows.append({"state": labels[s], "learned": ("stick", "hit")[actions[s]], "gap": float(gap),
                     "noise": float(noise), "near_tie": bool(gap <= noise)})
    return rows


def summarize(runs: list[dict], quick: bool) -> dict:
    data = runs[0]
    optimum = np.asarray(data["v_star"])
    start = blackjack().initial
    summary = {"seed": data["seed"], "epsilon of the behaviour policy": EPSILON}
    for which in ("model", "gymnasium"):
        part = data[which]
        differ = differences(np.asarray(part["actions"]), np.asarray(part["C"]), np.asarray(data["q_star"]),
                             np.asarray(data["optimal_actions"]))
        learned = np.asarray(part["learned_value"])
        name = "exact model's env" if which == "model" else "gymnasium Blackjack-v1"
        summary[f"{name}: episodes"] = part["episodes"]
        summary[f"{name}: states where the learned and optimal policies differ (of 210)"] = len(differ)
        summary[f"{name}: near-ties among them (|q* gap| <= {Z} sqrt(1/C(s,stick) + 1/C(s,hit)))"] = sum(
            row["near_tie"] for row in differ)
        for row in differ:
            summary[f"{name}: differs at {row['state']}"] = (
                f"learned {row['learned']}s; |q*(stick) - q*(hit)| = {row['gap']:.4f}, noise bound = "
                f"{row['noise']:.4f}" + (" (near-tie)" if row["near_tie"] else ""))
        summary[f"{name}: expected return per game, optimal / learned policy (exact)"] = (
            f"{start @ optimum:.5f} / {start @ learned:.5f}")
        summary[f"{name}: game value lost by the learned policy (exact)"] = round(float(start @ (optimum - learned)), 5)
        summary[f"{name}: max over states of v*(s) - v_learned(s) (exact)"] = round(
            float((optimum - learned)[DECISIONS].max()), 4)
        summary[f"{name}: seconds"] = round(part["seconds"], 2)
    return summary


#: The game value the learned policy may lose (the slow test's bound: 5% of |v*| = 0.043).
VALUE_TOLERANCE = 0.002


def checks(runs: list[dict], summary: dict) -> list[Check]:
    """The learned policy against Figure 5.2's optimum: the same but for near-ties, and nearly its value."""
    data = runs[0]
    start = blackjack().initial
    found = []
    for which, name in (("model", "the exact model's env"), ("gymnasium", "gymnasium Blackjack-v1")):
        part = data[which]
        differ = differences(np.asarray(part["actions"]), np.asarray(part["C"]), np.asarray(data["q_star"]),
                             np.asarray(data["optimal_actions"]))
        lost = float(start @ (np.asarray(data["v_star"]) - np.asarray(part["learned_value"])))
        claimed = which == "model"  # the claim; the shorter gymnasium run is reported beside it
        found += [
            Check(f"{name}, {part['episodes']:,} episodes: states off the Figure 5.2 policy that are not near-ties",
                  sum(not row["near_tie"] for row in differ), 0, "exact: value iteration on the Blackjack model",
                  0, f"a near-tie: |q* gap| <= {Z} sqrt(1/C(s, stick) + 1/C(s, hit)), a Bonferroni bound over the "
                  "210 states in units of the standard error of C returns of weight 1"),
            Check(f"{name}, {part['episodes']:,} episodes: game value lost by the learned policy", lost,
                  0.0 if claimed else None,
                  "exact: policy evaluation of both policies on the model" if claimed else "reported, not claimed",
                  VALUE_TOLERANCE if claimed else 0.0,
                  "5% of |v*| (the slow test's bound on the exact model)" if claimed else "", relation="at most"),
        ]
    return found


def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
    data = runs[0]
    actions = blackjack_grid(np.asarray(data["model"]["actions"]))
    optimal = blackjack_grid(np.asarray(data["optimal_actions"]))
    fig, axes = plt.subplots(2, 2, figsize=(9, 8))
    for row, usable in enumerate((1, 0)):
        name = "Usable ace" if usable else "No usable ace"
        _policy_map(axes[row, 0], actions[usable], f"$\\pi$ (off-policy MC control), {name}\nS = stick, H = hit",
                    marks=actions[usable] != optimal[usable])
        _policy_map(axes[row, 1], optimal[usable], f"$\\pi_*$ (value iteration), {name}")
    fig.suptitle(f"Off-policy MC control (§5.7) on Blackjack after {data['model']['episodes']:,} episodes "
                 f"(seed {data['seed']}, ε = {EPSILON}); red: states where the policies differ", fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.07, top=0.88, wspace=0.3, hspace=0.45)
    return [save(fig, out_dir / "off_policy_control.png")]


def _learn(env: gym.Env, n: int, seed: int, mdp) -> dict:
    began = time.perf_counter()
    result = off_policy_mc_control(env, gamma=1.0, n_episodes=n, epsilon=EPSILON, seed=seed)
    seconds = time.perf_counter() - began
    return {"episodes": n, "seconds": seconds, "actions": result.policy.argmax(axis=1), "C": result.C,
            "learned_value": policy_evaluation(mdp, result.policy, gamma=1.0, theta=1e-12).V}


@experiment("book-5.7-off-policy-control", chapter=5, summarize=summarize, plot=plot, checks=checks)
def run(seed: int, quick: bool) -> dict:
    """§5.7: off-policy MC control on Blackjack, against the exact optimal policy

    Off-policy MC control with weighted importance sampling and an epsilon-greedy behaviour policy
    (epsilon 0.2), 5,000,000 episodes on the exact Blackjack model's env and 200,000 on gymnasium's
    Blackjack-v1: the learned greedy policy beside the optimal one from value iteration, the states where
    they differ and whether those are near-ties, and the exact game value of the learned policy.
    """
    mdp = blackjack()
    optimum = value_iteration(mdp, gamma=1.0, theta=1e-12)
    on_model = _learn(mdp.to_env(), QUICK_EPISODES if quick else N_EPISODES, seed, mdp)
    gymnasium = _learn(BlackjackObservation(gym.make("Blackjack-v1", sab=True)),
                       QUICK_GYMNASIUM if quick else N_GYMNASIUM, seed, mdp)
    return {"seed": seed, "optimal_actions": optimum.policy.argmax(axis=1), "v_star": optimum.V,
            "q_star": q_from_v(mdp, optimum.V, 1.0), "model": on_model, "gymnasium": gymnasium}
