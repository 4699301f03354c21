"""Chapter 5, §5.5-5.7: off-policy Monte Carlo, learning about a target policy pi from episodes of another, b.

* :func:`off_policy_mc_prediction` -- §5.6, off-policy MC prediction (policy evaluation), Q ≈ q_pi
  (weighted importance sampling, or ordinary importance sampling with ``weighted=False``)
* :func:`off_policy_mc_control` -- §5.7, off-policy MC control, pi ≈ pi* (weighted importance
  sampling, the target made epsilon-soft as the behaviour policy)

The on-policy boxes (§5.1-5.4) are in :mod:`sutton.mc`; this module shares its conventions.

* **Importance sampling.** An episode played with the behaviour policy ``b`` tells about the
  target policy ``pi`` once each return is weighted by the ratio of the two policies'
  probabilities of the actions that followed: walking the episode backwards, ``W`` is the
  product of ``pi(A_k|S_k) / b(A_k|S_k)`` over the steps after ``t``. Ordinary importance
  sampling averages ``W G`` over the ``N(s, a)`` returns seen; weighted importance sampling
  divides by the sum ``C(s, a)`` of the weights instead. The box keeps both as running means
  (§5.6's incremental forms), so no list of returns is stored.
* **Coverage.** Every action pi can take must be possible under b (``pi(a|s) > 0`` only where
  ``b(a|s) > 0``); otherwise those returns would never be seen and the ratio divides by zero.
  :func:`off_policy_mc_prediction` refuses such a pair with a ``ValueError`` that names it.
* **Truncated episodes.** As in :mod:`sutton.mc`: an episode cut by a time limit starts its walk
  from the target policy's value of the last state, ``G = sum_a pi(a|S_T) Q(S_T, a)``
  (``max_a Q(S_T, a)`` in control), instead of 0; an env with no time limit raises
  :class:`sutton.envs.EndlessEpisodeError` after :data:`sutton.envs.MAX_EPISODE_STEPS` steps.
* **The env** is a :class:`sutton.envs.RecordingEnv` (stepped below the bookkeeping wrappers,
  with the time limit applied and each episode's return and length recorded).
* **Randomness.** One ``rng = np.random.default_rng(seed)`` per call; it seeds the env's first
  ``reset`` and draws every action, so a seed gives identical results.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from sutton.checks import check_gamma, check_in_range, check_positive_int
from sutton.envs import InitialValues, RecordingEnv, initial_values
from sutton.policies import EpsilonGreedy, greedy_policy, validate_policy
from sutton.results import NpzResult

__all__ = [
    "OffPolicyPredictionResult",
    "OffPolicyControlResult",
    "off_policy_mc_prediction",
    "off_policy_mc_control",
]

#: The functions a student writes in ``python -m sutton exercise mc_off_policy``.
EXERCISES = ("off_policy_mc_prediction", "off_policy_mc_control")

_BLOCK = 4096  # uniforms drawn per call to the generator


@dataclass(frozen=True)
class OffPolicyPredictionResult(NpzResult):
    """Result of :func:`off_policy_mc_prediction`.

    Attributes:
        Q: the estimate of q_pi, shape ``(n_states, n_actions)``; 0 where no return was seen.
        C: ``C(s, a)``, the sum of the importance-sampling weights ``W`` of the returns averaged
            into ``Q(s, a)`` (weighted importance sampling's denominator).
        N: ``N(s, a)``, the number of returns averaged into ``Q(s, a)`` (ordinary importance
            sampling's denominator; with ``weighted=True``, only the returns with ``W > 0``).
        pi: the target policy, shape ``(n_states, n_actions)``.
        b: the behaviour policy, shape ``(n_states, n_actions)``.
        episode_returns: each episode's undiscounted sum of rewards (played with b).
        episode_lengths: each episode's number of steps.

    ``result.save(path)`` writes it to ``.npz``; ``OffPolicyPredictionResult.load(path)`` reads it back.
    """

    Q: np.ndarray
    C: np.ndarray
    N: np.ndarray
    pi: np.ndarray
    b: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray

    @property
    def V(self) -> np.ndarray:
        """The target policy's value under ``Q``: ``sum_a pi(a|s) Q(s, a)``."""
        return (self.pi * self.Q).sum(axis=1)


@dataclass(frozen=True)
class OffPolicyControlResult(NpzResult):
    """Result of :func:`off_policy_mc_control`.

    Attributes:
        Q: the action-value estimates, shape ``(n_states, n_actions)``; ``Q_init`` for pairs
            never updated, ``-inf`` for actions a state does not have.
        C: ``C(s, a)``, the cumulative importance-sampling weights of each pair.
        policy: the target policy pi, greedy in ``Q`` (one-hot rows, ties to the lowest index).
        episode_returns: each episode's undiscounted sum of rewards (played with the behaviour policy).
        episode_lengths: each episode's number of steps.

    ``result.save(path)`` writes it to ``.npz``; ``OffPolicyControlResult.load(path)`` reads it back.
    """

    Q: np.ndarray
    C: np.ndarray
    policy: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray

    @property
    def V(self) -> np.ndarray:
        """``max_a Q(s, a)``, the value of the greedy target policy under ``Q``."""
        return self.Q.max(axis=1)


# ---------------------------------------------------------------------------- §5.6
def off_policy_mc_prediction(
    env: gym.Env,
    pi: np.ndarray,
    b: np.ndarray,
    gamma: float = 1.0,
    n_episodes: int = 10_000,
    seed: int | np.random.Generator | None = None,
    weighted: bool = True,
    Q_init: InitialValues = None,
    max_episode_steps: int | None = None,
) -> OffPolicyPredictionResult:
    """§5.6, Off-policy MC prediction (policy evaluation), for estimating Q ≈ q_pi.

    Pseudocode:

    1. Given a target policy pi, start with any Q(s, a) (here 0) and C(s, a) = 0.
    2. Repeat for each episode: play one episode with a behaviour policy b that covers pi,
       S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T; set G = 0 and W = 1.
    3. Walk it backwards, t = T-1 down to 0, while W is not 0: G = gamma G + R_{t+1};
       C(S_t, A_t) = C(S_t, A_t) + W; Q(S_t, A_t) = Q(S_t, A_t) + W / C(S_t, A_t) (G - Q(S_t, A_t));
       then W = W pi(A_t|S_t) / b(A_t|S_t).

    That is weighted importance sampling, every visit. With ``weighted=False`` it is ordinary
    importance sampling in the same incremental form: N(S_t, A_t) = N(S_t, A_t) + 1 and
    Q(S_t, A_t) = Q(S_t, A_t) + (W G - Q(S_t, A_t)) / N(S_t, A_t). Ordinary sampling averages
    over every return, those of weight 0 included (they pull Q towards 0), so its walk cannot
    stop when W becomes 0; the weighted walk can, since a weight of 0 changes nothing.

    ``W`` at time t is the ratio of the steps *after* t: Q(S_t, A_t) is conditioned on A_t, so
    the first action needs no correction. A truncated episode (a time limit) starts its walk
    from ``G = sum_a pi(a|S_T) Q(S_T, a)`` instead of 0.

    Args:
        env: a gymnasium env with Discrete observation and action spaces.
        pi: the target policy, shape ``(n_states, n_actions)``, rows summing to 1.
        b: the behaviour policy that plays the episodes, same shape; it must cover pi.
        gamma: discount rate in [0, 1].
        n_episodes: number of episodes (>= 1).
        seed: seed or generator; the same seed gives the same result.
        weighted: weighted importance sampling (the box), or ordinary (``False``).
        Q_init: initial Q (a number, an array, or ``f(rng, shape)``); zeros when omitted.
        max_episode_steps: truncate episodes after this many steps.

    Returns:
        OffPolicyPredictionResult with ``Q``, ``C``, ``N``, ``pi``, ``b``, ``episode_returns``
        and ``episode_lengths``; ``result.V`` is ``sum_a pi(a|s) Q(s, a)``.

    Raises:
        TypeError: the env's spaces are not Discrete.
        ValueError: a malformed policy; b does not cover pi (the message says "does not cover"
            and names the state and action where ``pi(a|s) > 0`` but ``b(a|s) = 0``); gamma
            outside [0, 1]; n_episodes < 1.
        EndlessEpisodeError: an episode that never ends (no time limit and
            ``sutton.envs.MAX_EPISODE_STEPS`` steps).

    Example:
        >>> from sutton.models import gridworld
        >>> mdp = gridworld()
        >>> left = np.eye(4)[[3] * 16]  # the target: always left (action 3)
        >>> result = off_policy_mc_prediction(mdp.to_env(max_episode_steps=100), left, mdp.uniform_policy(),
        ...                                   n_episodes=3000, seed=0)
        >>> round(float(result.Q[1, 3]), 6)  # q_pi(1, left) = -1: one step into the corner
        -1.0
    """
    rng = np.random.default_rng(seed)
    env, Q, pi, b = _prediction_setup(env, rng, pi, b, gamma, n_episodes, Q_init, max_episode_steps)
    sample_b = _policy_sampler(b, rng)  # A ~ b(.|S)
    ratio = (pi / np.where(b > 0, b, 1.0)).tolist()  # pi(a|s) / b(a|s) (0 where pi is 0)
    pi_rows = pi.tolist()

    # Initialize: Q(s, a) arbitrarily, C(s, a) <- 0 (and N(s, a) <- 0 for ordinary importance sampling)
    C = [[0.0] * env.n_actions for _ in range(env.n_states)]
    N = [[0] * env.n_actions for _ in range(env.n_states)]

    # Loop forever (for each episode):
    for _ in range(n_episodes):
        # Generate an episode following b: S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T
        S = env.reset()
        pairs, rewards = [], []
        while True:
            A = sample_b(S)
            pairs.append((S, A))
            S, R, terminated, truncated, _ = env.step(A)
            rewards.append(R)
            if terminated or truncated:
                break
        # G <- 0 (a truncated episode: its unknown rest is estimated by sum_a pi(a|S_T) Q(S_T, a)); W <- 1
        G = 0.0 if terminated else sum(p * q for p, q in zip(pi_rows[S], Q[S]) if p > 0)
        W = 1.0
        # Loop for each step of the episode, t = T-1, T-2, ..., 0 (weighted: while W != 0):
        for t in range(len(pairs) - 1, -1, -1):
            S, A = pairs[t]
            # G <- gamma G + R_{t+1}
            G = gamma * G + rewards[t]
            # C(S_t, A_t) <- C(S_t, A_t) + W (and N(S_t, A_t) <- N(S_t, A_t) + 1)
            C[S][A] += W
            N[S][A] += 1
            if weighted:
                # Q(S_t, A_t) <- Q(S_t, A_t) + W / C(S_t, A_t) [G - Q(S_t, A_t)]
                Q[S][A] += W / C[S][A] * (G - Q[S][A])
            else:
                # Ordinary: Q(S_t, A_t) <- Q(S_t, A_t) + [W G - Q(S_t, A_t)] / N(S_t, A_t)
                Q[S][A] += (W * G - Q[S][A]) / N[S][A]
            # W <- W pi(A_t|S_t) / b(A_t|S_t)
            W *= ratio[S][A]
            if weighted and W == 0.0:
                break  # exit the walk: every earlier return has weight 0

    return OffPolicyPredictionResult(np.array(Q), np.array(C), np.array(N), pi, b,
                                     np.array(env.episode_returns, dtype=float), np.array(env.episode_lengths))


# ---------------------------------------------------------------------------- §5.7
def off_policy_mc_control(
    env: gym.Env,
    gamma: float = 1.0,
    n_episodes: int = 10_000,
    epsilon: float = 0.1,
    seed: int | np.random.Generator | None = None,
    Q_init: InitialValues = None,
    max_episode_steps: int | None = None,
) -> OffPolicyControlResult:
    """§5.7, Off-policy MC control, for estimating pi ≈ pi*.

    Pseudocode:

    1. Start with any Q(s, a) (here ``Q_init``, 0 by default), C(s, a) = 0 and the target
       pi(s) = argmax_a Q(s, a) (ties broken consistently).
    2. Repeat for each episode: choose a soft behaviour policy b; play one episode with it,
       S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T; set G = 0 and W = 1.
    3. Walk it backwards, t = T-1 down to 0: G = gamma G + R_{t+1}; C(S_t, A_t) = C(S_t, A_t) + W;
       Q(S_t, A_t) = Q(S_t, A_t) + W / C(S_t, A_t) (G - Q(S_t, A_t)); pi(S_t) = argmax_a Q(S_t, a).
       If A_t is not pi(S_t), stop the walk (earlier steps would get weight 0); otherwise
       W = W / b(A_t|S_t) (the target's probability of A_t is 1).

    The behaviour policy of each episode is the target made epsilon-soft: with probability
    ``epsilon`` an available action uniformly at random, otherwise ``pi(S)``, the target's
    action at the episode's start (the greedy action of Q, ties broken by the lowest action
    index, as ``result.policy`` breaks them). So ``b(A|s) = epsilon / |A(s)|``, plus
    ``1 - epsilon`` if ``A = pi(s)``, and on the target's own actions the walk divides ``W`` by
    ``1 - epsilon + epsilon / |A(s)|`` only. (An epsilon-greedy b that splits ties among the
    tied actions, as :class:`~sutton.policies.EpsilonGreedy` does elsewhere, gives the target's
    action in a state still at ``Q_init`` the probability ``1 / |A(s)|``: the walk then
    multiplies ``W`` by ``|A(s)|`` at every such state, and on the racetrack of Exercise 5.12
    the sums ``C`` of a few early episodes reach 1e21 and freeze the estimates they touch.)
    A truncated episode starts its walk from ``G = max_a Q(S_T, a)`` instead of 0.

    Args:
        env: a gymnasium env with Discrete observation and action spaces.
        gamma: discount rate in [0, 1].
        n_episodes: number of episodes (>= 1).
        epsilon: the behaviour policy's exploration rate, in (0, 1] (0 would not be soft).
        seed: seed or generator; the same seed gives the same result.
        Q_init: initial Q (a number, an array, or ``f(rng, shape)``); zeros when omitted.
        max_episode_steps: truncate episodes after this many steps.

    Returns:
        OffPolicyControlResult with ``Q``, ``C``, the greedy one-hot ``policy``,
        ``episode_returns`` and ``episode_lengths``.

    Raises:
        TypeError: the env's spaces are not Discrete.
        ValueError: epsilon outside (0, 1], gamma outside [0, 1], n_episodes < 1, a malformed Q_init.
        EndlessEpisodeError: an episode that never ends (no time limit and
            ``sutton.envs.MAX_EPISODE_STEPS`` steps).

    Example:
        >>> from sutton.models import gridworld
        >>> result = off_policy_mc_control(gridworld().to_env(max_episode_steps=100), n_episodes=3000,
        ...                                epsilon=0.3, seed=0, Q_init=-20.0)
        >>> int(result.policy[1].argmax()), int(result.policy[14].argmax())  # left to corner 0, right to 15
        (3, 1)

    Initial values matter here: Q = 0 lies above every true value of the grid world (all rewards
    are -1), so untried actions stay greedy, and episodes that walk into a wall until the time
    limit bootstrap from that optimism; the target is then learned much more slowly. A
    pessimistic ``Q_init`` (here -20) avoids both.
    """
    rng = np.random.default_rng(seed)
    env, Q, epsilon, available, n_available, soft = _control_setup(env, rng, gamma, n_episodes, epsilon, Q_init,
                                                                   max_episode_steps)

    # Initialize: Q(s, a) arbitrarily, C(s, a) <- 0, pi(s) <- argmax_a Q(s, a) (ties: the lowest index)
    C = [[0.0] * env.n_actions for _ in range(env.n_states)]
    pi = [row.index(max(row)) for row in Q]

    # Loop forever (for each episode):
    for _ in range(n_episodes):
        # b <- any soft policy: pi made epsilon-soft; generate an episode using b: S_0, A_0, R_1, ..., R_T
        S = env.reset()
        pairs, rewards, b_probs = [], [], []
        while True:
            A = soft(pi[S], epsilon, available[S])
            pairs.append((S, A))
            b_probs.append(epsilon / n_available[S] + (1.0 - epsilon if A == pi[S] else 0.0))  # b(A|S)
            S, R, terminated, truncated, _ = env.step(A)
            rewards.append(R)
            if terminated or truncated:
                break
        # G <- 0 (a truncated episode: its unknown rest is estimated by max_a Q(S_T, a)); W <- 1
        G = 0.0 if terminated else max(Q[S])
        W = 1.0
        # Loop for each step of the episode, t = T-1, T-2, ..., 0:
        for t in range(len(pairs) - 1, -1, -1):
            S, A = pairs[t]
            # G <- gamma G + R_{t+1}
            G = gamma * G + rewards[t]
            # C(S_t, A_t) <- C(S_t, A_t) + W
            C[S][A] += W
            # Q(S_t, A_t) <- Q(S_t, A_t) + W / C(S_t, A_t) [G - Q(S_t, A_t)]
            Q[S][A] += W / C[S][A] * (G - Q[S][A])
            # pi(S_t) <- argmax_a Q(S_t, a) (ties: the lowest index)
            pi[S] = Q[S].index(max(Q[S]))
            # If A_t != pi(S_t) then exit the inner loop (proceed to the next episode)
            if A != pi[S]:
                break
            # W <- W / b(A_t|S_t)
            W /= b_probs[t]

    Q = np.array(Q)
    return OffPolicyControlResult(Q, np.array(C), greedy_policy(Q, env.mask),
                                  np.array(env.episode_returns, dtype=float), np.array(env.episode_lengths))


# ---------------------------------------------------------------------------- plumbing
def _prediction_setup(env, rng, pi, b, gamma, n_episodes, Q_init, max_episode_steps) -> tuple:
    """The checks and the env of :func:`off_policy_mc_prediction`: ``(env, Q, pi, b)``.

    ``env`` is the :class:`~sutton.envs.RecordingEnv` (seeded by a first reset from ``rng``), ``Q`` the
    initial table as lists, ``pi`` and ``b`` the validated policies; refuses a b that does not cover pi.
    """
    env = RecordingEnv(env, "off_policy_mc_prediction", max_episode_steps, rng)
    check_gamma(gamma)
    check_positive_int(n_episodes, "n_episodes")
    pi = validate_policy(pi, env.n_states, env.n_actions, env.mask, name="pi")
    b = validate_policy(b, env.n_states, env.n_actions, env.mask, name="b")
    uncovered = np.argwhere((pi > 0) & (b == 0))
    if uncovered.size:
        s, a = uncovered[0].tolist()
        raise ValueError(
            f"the behaviour policy b does not cover the target pi: pi({a}|{s}) = {pi[s, a]:g} > 0 but b({a}|{s}) = 0 "
            f"(state {s}, action {a}; {len(uncovered)} such pairs). Off-policy learning needs b(a|s) > 0 wherever "
            "pi(a|s) > 0, or the returns of those actions are never seen"
        )
    Q = initial_values(Q_init, (env.n_states, env.n_actions), rng, "Q")
    env.reset()  # seeds the env from rng (the first episode starts with a reset of its own)
    return env, Q.tolist(), pi, b


def _control_setup(env, rng, gamma, n_episodes, epsilon, Q_init, max_episode_steps) -> tuple:
    """The checks and the env of :func:`off_policy_mc_control`: ``(env, Q, epsilon, available, n_available, soft)``.

    ``Q`` is the initial table as lists with ``-inf`` for the actions a state lacks (they never
    win a max), ``available[s]`` the actions of ``s`` (``None`` when all exist), ``n_available[s]``
    their number |A(s)|, and
    ``soft(action, epsilon, available)`` the package's epsilon-soft choice around ``action``
    (:meth:`~sutton.policies.EpsilonGreedy.soft`) drawing from ``rng``.
    """
    env = RecordingEnv(env, "off_policy_mc_control", max_episode_steps, rng)
    check_gamma(gamma)
    check_positive_int(n_episodes, "n_episodes")
    epsilon = check_in_range(epsilon, "epsilon", 0.0, 1.0, open_low=True)
    Q = initial_values(Q_init, (env.n_states, env.n_actions), rng, "Q")
    if env.mask is not None:
        Q = np.where(env.mask, Q, -np.inf)
    available = env.available or [None] * env.n_states
    n_available = [env.n_actions if actions is None else len(actions) for actions in available]
    soft = EpsilonGreedy(env.n_actions, rng).soft
    env.reset()  # seeds the env from rng (the first episode starts with a reset of its own)
    return env, Q.tolist(), epsilon, available, n_available, soft


def _policy_sampler(pi: np.ndarray, rng: np.random.Generator):
    """A function state -> action drawn from ``pi(.|state)`` with uniforms from ``rng`` drawn in blocks.

    Cumulative sums from each row's last action of positive probability on are set above any
    uniform, so an action of probability 0 is never drawn (nor, after rounding, one past the end).
    """
    cumulative = np.cumsum(pi, axis=1)
    for s, row in enumerate(pi):
        cumulative[s, np.flatnonzero(row > 0)[-1]:] = 2.0
    cumulative = cumulative.tolist()
    uniforms: list[float] = []

    def sample(S: int) -> int:
        nonlocal uniforms
        if not uniforms:
            uniforms = rng.random(_BLOCK).tolist()
        return bisect.bisect_right(cumulative[S], uniforms.pop())

    return sample


# ---------------------------------------------------------------------------- the fast path of Figures 5.3 and 5.4
_CHUNK = 1 << 18  # episodes per run simulated at once by _importance_sampling_curves


def _importance_sampling_curves(mdp, pi: np.ndarray, b: np.ndarray, start: int, n_runs: int, n_episodes: int,
                                rng: np.random.Generator, gamma: float = 1.0,
                                checkpoints: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ordinary and weighted importance-sampling estimates of v_pi(start), for many runs at once.

    §5.5's estimators for one state: episodes start in ``start`` and are played with ``b`` on the
    exact model ``mdp`` (a :class:`~sutton.mdp.TabularMDP`); episode ``i`` gives its return
    ``G_i`` and the ratio ``rho_i`` of pi's and b's probabilities of all its actions. After ``n``
    episodes the ordinary estimate is ``sum rho_i G_i / n`` and the weighted one
    ``sum rho_i G_i / sum rho_i`` (0 while the sum of ratios is 0). Every run is independent.
    For a deterministic pi the weighted estimate is the box's ``Q(start, pi(start))`` on the same
    episodes, and the ordinary one ``pi(a|s) / b(a|s) * N(s, a) / n * Q(s, a)`` with the box's
    ordinary ``Q`` (tests/test_mc_off_policy.py checks both).

    Returns ``(checkpoints, ordinary, weighted)``, the estimates of shape ``(n_runs, len(checkpoints))``
    after each episode count in ``checkpoints`` (every count 1..n_episodes when omitted).
    """
    checkpoints = np.arange(1, n_episodes + 1) if checkpoints is None else np.asarray(checkpoints, dtype=np.int64)
    ordinary = np.empty((n_runs, len(checkpoints)))
    weighted = np.empty((n_runs, len(checkpoints)))
    model = _OutcomeTables(mdp, pi, b)
    sums, done = (np.zeros((n_runs, 1)), np.zeros((n_runs, 1))), 0
    while done < n_episodes:
        m = min(_CHUNK, n_episodes - done)
        rho, G = model.episodes(start, n_runs * m, rng, gamma)
        chunk_ordinary, chunk_weighted, sums = _estimates(rho.reshape(n_runs, m), G.reshape(n_runs, m), sums, done)
        here = (checkpoints > done) & (checkpoints <= done + m)
        ordinary[:, here] = chunk_ordinary[:, checkpoints[here] - done - 1]
        weighted[:, here] = chunk_weighted[:, checkpoints[here] - done - 1]
        done += m
    return checkpoints, ordinary, weighted


def _estimates(rho: np.ndarray, G: np.ndarray, sums: tuple = (0.0, 0.0), done: int = 0) -> tuple:
    """Running ordinary and weighted estimates along axis 1 of episodes' ratios ``rho`` and returns ``G``.

    ``sums`` are the sums of ``rho G`` and ``rho`` over the ``done`` episodes before these (per run,
    shape ``(n_runs, 1)``). Returns ``(ordinary, weighted, sums)`` with the new sums.
    """
    sum_rho_G = np.cumsum(rho * G, axis=1) + sums[0]
    sum_rho = np.cumsum(rho, axis=1) + sums[1]
    ordinary = sum_rho_G / np.arange(done + 1, done + rho.shape[1] + 1)
    weighted = np.divide(sum_rho_G, sum_rho, out=np.zeros(sum_rho.shape), where=sum_rho > 0)
    return ordinary, weighted, (sum_rho_G[:, -1:], sum_rho[:, -1:])


class _OutcomeTables:
    """A TabularMDP's outcomes and two policies as padded arrays, to play many episodes at once."""

    def __init__(self, mdp, pi: np.ndarray, b: np.ndarray) -> None:
        width = max(len(outcomes) for actions in mdp.transitions for outcomes in actions)
        shape = (mdp.n_states, mdp.n_actions, width)
        self.cumulative, self.next_state = np.full(shape, 2.0), np.zeros(shape, dtype=np.int64)
        self.reward, self.terminated = np.zeros(shape), np.ones(shape, dtype=bool)
        for s, actions in enumerate(mdp.transitions):
            for a, outcomes in enumerate(actions):
                k = len(outcomes)
                self.cumulative[s, a, : k - 1] = np.cumsum([o[0] for o in outcomes])[:-1]  # the last outcome: the rest
                self.next_state[s, a, :k], self.reward[s, a, :k], self.terminated[s, a, :k] = zip(
                    *[(o[1], o[2], o[3]) for o in outcomes])
        self.b_cumulative = np.cumsum(b, axis=1)
        for s, row in enumerate(b):
            self.b_cumulative[s, np.flatnonzero(row > 0)[-1]:] = 2.0  # never an action of probability 0
        self.ratio = pi / np.where(b > 0, b, 1.0)

    def episodes(self, start: int, m: int, rng: np.random.Generator, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """``(rho, G)`` of ``m`` episodes from ``start`` played with b, all steps of all episodes at once.

        Raises:
            EndlessEpisodeError: some episode ran ``MAX_EPISODE_STEPS`` steps.
        """
        from sutton.envs import MAX_EPISODE_STEPS, EndlessEpisodeError

        rho, G, discount = np.ones(m), np.zeros(m), np.ones(m)
        alive, S = np.arange(m), np.full(m, start)
        for _ in range(MAX_EPISODE_STEPS):
            A = (rng.random(len(alive))[:, None] >= self.b_cumulative[S]).sum(axis=1)
            rho[alive] *= self.ratio[S, A]
            k = (rng.random(len(alive))[:, None] >= self.cumulative[S, A]).sum(axis=1)
            G[alive] += discount[alive] * self.reward[S, A, k]
            discount[alive] *= gamma
            going = ~self.terminated[S, A, k]
            alive, S = alive[going], self.next_state[S, A, k][going]
            if not len(alive):
                return rho, G
        raise EndlessEpisodeError("_importance_sampling_curves", MAX_EPISODE_STEPS)
