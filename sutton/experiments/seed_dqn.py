"""The seed notebook's DQN on CartPole-v1, MountainCar-v0 and Acrobot-v1, beside this package's tuned defaults.

The seed (a 2019 Keras notebook) trained a DQN with two hidden ReLU layers of ``hidden``
units (He-uniform initialisation), MSE loss, Adam at 1e-3, gamma 0.99, a replay memory of the
last 2,000 transitions, minibatches of 64 from the 1,000th step on (one gradient step per env
step), a target network copied at the end of every episode, and an epsilon that starts at 1
and is multiplied by 0.999 after every step down to 0.01. It stopped when the last 10
episodes averaged above 490 (which only CartPole can reach). Its claims: CartPole "average
results in the mid-hundreds", MountainCar "consistently reaching the goal in under 120 steps",
Acrobot "consistently ... under 100 steps, often around 75".

Each seed runs three variants for the seed's number of episodes with the same stop rule, then
evaluates the final network greedily for 100 episodes on a separate env:

* ``seed``: the seed's hyperparameters, with gymnasium's semantics (a time-limit cut is not
  terminal, its target bootstraps);
* ``seed_done``: the same, with the seed's own semantics: gym 0.x reported the time limit as
  ``done``, which the seed treated as a terminal state (:class:`TimeLimitAsTerminal`);
* ``tuned``: :func:`sutton.dqn.dqn`'s defaults (its 64x64 network, not the seed's width).

Other deviations from the seed: the MSE is taken on the chosen action's Q-value only (Keras
averaged it over all actions with zero error on the others, a factor 1/|A| in the gradient
that Adam's normalisation cancels); minibatches are drawn with replacement; Adam's epsilon is
1e-8 (Keras: 1e-7).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from sutton.dqn import dqn
from sutton.experiments import Experiment, register
from sutton.policies import exponential_schedule

#: The seed notebook's DQNAgent hyperparameters, in :func:`sutton.dqn.dqn`'s terms.
SEED_HYPERPARAMETERS = dict(
    lr=1e-3,
    gamma=0.99,
    batch_size=64,
    buffer_size=2000,
    learning_starts=1000,
    train_freq=1,
    gradient_steps=1,
    target_update_interval="episode",
    epsilon=exponential_schedule(1.0, 0.01, 0.999),
    double=False,
    loss="mse",
    max_grad_norm=None,
    init="he_uniform",
)

#: Per environment: the seed's episode budget, hidden width, and what it reported.
ENVS = {
    "cartpole": dict(env_id="CartPole-v1", episodes=300, hidden=24,
                     seed_claim="mean return 'in the mid-hundreds' (out of 500)"),
    "mountaincar": dict(env_id="MountainCar-v0", episodes=500, hidden=128,
                        seed_claim="'consistently reaching the goal in under 120 steps', often under 100"),
    "acrobot": dict(env_id="Acrobot-v1", episodes=500, hidden=128,
                    seed_claim="'consistently ... under 100 steps, and often around 75'"),
}
EVAL_EPISODES = 100
QUICK_EPISODES = 6
QUICK_STEPS = 600
VARIANTS = ("seed", "seed_done", "tuned")
NAMES = {"seed": "seed hyperparameters", "seed_done": "seed hyperparameters, time limit = terminal",
         "tuned": "sutton tuned defaults"}


class TimeLimitAsTerminal(gym.Wrapper):
    """gym 0.x semantics: an episode cut by the time limit ends as if in a terminal state.

    The seed notebook's ``done`` was True at the time limit too, and it used ``done`` as
    "terminal" in its targets. This wrapper reports ``truncated`` as ``terminated`` so that
    :func:`sutton.dqn.dqn` reproduces that (not what the package otherwise does).
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated or truncated, False, info


def _stop_rule(info: dict) -> bool:
    """The seed's rule: stop when the last 10 episodes averaged above 490."""
    return info["event"] == "episode" and float(np.mean(info["episode_returns"][-10:])) > 490


def _train(key: str, variant: str, seed: int, quick: bool) -> dict:
    spec = ENVS[key]
    episodes = QUICK_EPISODES if quick else spec["episodes"]
    env = gym.make(spec["env_id"])
    if variant == "seed_done":
        env = TimeLimitAsTerminal(env)
    if variant in ("seed", "seed_done"):
        kwargs = dict(SEED_HYPERPARAMETERS, hidden=(spec["hidden"], spec["hidden"]))
        if quick:
            kwargs["learning_starts"] = 200
    else:
        kwargs = dict(learning_starts=200) if quick else {}
    if quick:
        kwargs["total_steps"] = QUICK_STEPS
    result = dqn(env, n_episodes=episodes, seed=seed, callback=_stop_rule, **kwargs)
    eval_returns = result.evaluate(gym.make(spec["env_id"]), n_episodes=1 if quick else EVAL_EPISODES, seed=10_000 + seed)
    return {
        "episode_returns": result.episode_returns,
        "episode_lengths": result.episode_lengths,
        "total_steps": result.total_steps,
        "train_seconds": result.train_seconds,
        "stopped_early": bool(len(result.episode_returns) < episodes),
        "eval_returns": eval_returns,
    }


def _make_run(key: str):
    def run(seed: int, quick: bool) -> dict:
        return {variant: _train(key, variant, seed, quick) for variant in VARIANTS}

    return run


def _lengths_summary(values: np.ndarray) -> str:
    return f"{np.median(values):.1f} [{np.min(values):.1f}, {np.max(values):.1f}]"


def _make_summarize(key: str):
    spec = ENVS[key]

    def summarize(runs: list[dict], quick: bool) -> dict:
        summary: dict = {"seeds": len(runs), "seed notebook claimed": spec["seed_claim"]}
        for variant in VARIANTS:
            rs = [r[variant] for r in runs]
            last100 = np.array([np.mean(r["episode_returns"][-100:]) for r in rs])
            greedy = np.array([np.mean(r["eval_returns"]) for r in rs])
            name = NAMES[variant]
            summary[f"{name}: mean return of the last 100 training episodes, median [min, max] over seeds"] = \
                _lengths_summary(last100)
            summary[f"{name}: final greedy policy, mean return over {EVAL_EPISODES} episodes, median [min, max]"] = \
                _lengths_summary(greedy)
            if key == "cartpole":
                summary[f"{name}: seeds that met the stop rule (last 10 > 490)"] = \
                    f"{sum(r['stopped_early'] for r in rs)} of {len(rs)}"
                summary[f"{name}: episodes used, per seed"] = [len(r["episode_returns"]) for r in rs]
            else:
                steps = np.array([np.mean(-np.asarray(r["eval_returns"])) for r in rs])
                summary[f"{name}: final greedy policy, mean steps per episode (= -return), per seed"] = \
                    [round(float(s), 1) for s in steps]
                summary[f"{name}: seeds whose greedy policy averages under 120 steps"] = \
                    f"{int(np.sum(steps < 120))} of {len(rs)}"
                summary[f"{name}: seeds whose greedy policy averages under 100 steps"] = \
                    f"{int(np.sum(steps < 100))} of {len(rs)}"
            summary[f"{name}: env steps, median"] = float(np.median([r["total_steps"] for r in rs]))
            summary[f"{name}: training seconds, median"] = round(float(np.median([r["train_seconds"] for r in rs])), 1)
        return summary

    return summarize


def _smooth(x: np.ndarray, window: int = 10) -> np.ndarray:
    """Trailing moving average (the mean of the last `window` episodes, fewer at the start)."""
    c = np.cumsum(np.insert(np.asarray(x, dtype=float), 0, 0.0))
    n = np.arange(1, len(x) + 1)
    lo = np.maximum(n - window, 0)
    return (c[n] - c[lo]) / (n - lo)


def _make_plot(key: str):
    spec = ENVS[key]

    def plot(runs: list[dict], summary: dict, out_dir: Path) -> list[Path]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.8))
        colours = {"seed": "tab:orange", "seed_done": "tab:red", "tuned": "tab:blue"}
        width = f"hidden {spec['hidden']}x{spec['hidden']}"
        labels = {"seed": f"seed hyperparameters ({width})",
                  "seed_done": f"seed hyperparameters, time limit = terminal ({width})",
                  "tuned": "sutton tuned defaults (hidden 64x64)"}
        for variant in VARIANTS:
            curves = [_smooth(r[variant]["episode_returns"]) for r in runs]
            n = max(len(c) for c in curves)
            # A run that met the stop rule ended early; it holds its last average from then on.
            held = np.array([np.concatenate([c, np.full(n - len(c), c[-1])]) for c in curves])
            episodes = np.arange(1, n + 1)
            for c in curves:
                ax.plot(np.arange(1, len(c) + 1), c, color=colours[variant], alpha=0.3, linewidth=0.7)
            ax.plot(episodes, np.median(held, axis=0), color=colours[variant], linewidth=2,
                    linestyle="--" if variant == "seed_done" else "-", label=labels[variant] + ": median over seeds")
        if key == "cartpole":
            ax.axhline(475, color="grey", linestyle=":", linewidth=1)
        else:
            for steps in (100, 120):
                ax.axhline(-steps, color="grey", linestyle=":", linewidth=1)
        ax.set_xlabel("episode")
        ax.set_ylabel("return (moving average of 10 episodes)")
        ax.set_title(f"DQN on {spec['env_id']}: {len(runs)} seeds (thin lines), median (thick)", fontsize=10)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=8, frameon=False)
        fig.tight_layout()
        path = out_dir / f"seed-dqn-{key}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return [path]

    return plot


for _key, _spec in ENVS.items():
    register(Experiment(
        name=f"seed-dqn-{_key}",
        title=f"Seed notebook: DQN on {_spec['env_id']} ({_spec['episodes']} episodes), seed hyperparameters vs tuned defaults",
        chapter=16,
        run=_make_run(_key),
        summarize=_make_summarize(_key),
        plot=_make_plot(_key),
        default_seeds=5,
        description=(
            f"The seed notebook's DQNLearn('{_spec['env_id']}', {_spec['episodes']}, {_spec['hidden']}) with its "
            "hyperparameters (replay of 2,000, batch 64, target copied every episode, epsilon x0.999 per step), "
            "with gymnasium's truncation semantics and with the seed's (time limit = terminal), beside "
            "sutton.dqn.dqn's tuned defaults, for the same episode budget and stop rule; learning curves over "
            "seeds and a 100-episode greedy evaluation of the final network against the seed's claim."
        ),
    ))
