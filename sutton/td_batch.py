"""Many independent runs of a tabular TD method at once: R runs on a :class:`~sutton.mdp.TabularMDP`, stepped together.

The book's learning curves are averages over many runs: Figure 6.3 averages 50,000 runs of
100 episodes for each method and step size. A Python loop of a box (:mod:`sutton.td`) runs a
few hundred thousand steps per second; here the runs are the rows of numpy arrays and every
step of every run is one numpy operation over all the rows, which runs tens of millions of
run-steps per second. The functions of :mod:`sutton.td` stay the readable reference: each
function here names the box it batches, and ``tests/test_td_batch.py`` tests it against that
box (the same statistics within their standard errors; on a deterministic model with
``epsilon = 0`` and no ties, every run's ``Q`` equal to the box's, bit for bit).

* :func:`sarsa_runs`, :func:`q_learning_runs`, :func:`expected_sarsa_runs`,
  :func:`double_q_learning_runs`: the control boxes of §6.4-6.7;
* :func:`td0_prediction_runs`: §6.1's TD(0), and :func:`constant_alpha_mc_prediction_runs`: the
  constant-alpha Monte Carlo of eq. 6.1 (Example 6.2 compares the two).

What they share:

* **A model, not an env**: the runs step the model's dynamics directly (its outcome lists, as
  :class:`~sutton.mdp.TabularEnv` samples them), with its start distribution ``initial``,
  its ``action_mask`` (states with fewer actions: exploration draws only from the state's
  actions; the entries of missing actions are ``-inf`` in ``Q`` and never win a max) and its
  terminating transitions (the target is the reward alone; no bootstrap). A time limit
  (``max_episode_steps``) *truncates*: the episode ends and the target still bootstraps. With
  no limit, an episode of :data:`sutton.envs.MAX_EPISODE_STEPS` steps raises
  :class:`~sutton.envs.EndlessEpisodeError`, as in the boxes.
* **Constant step sizes, one per run allowed**: ``alpha`` is a number or an array of shape
  ``(n_runs,)``, so that runs with several step sizes batch together (Figure 6.3's curves);
  ``epsilon`` is a number. (The boxes' schedules are not batched.)
* **The package's epsilon-greedy tie rule** (:mod:`sutton.policies`): with probability
  ``epsilon`` an available action uniformly at random, otherwise one of the tied greedy
  actions uniformly at random. One uniform ``u`` makes the whole choice: ``u < epsilon``
  explores with action ``floor(u / epsilon * |A(s)|)``, otherwise the greedy action number
  ``floor((u - epsilon) / (1 - epsilon) * k)`` among the ``k`` tied ones (both are uniform,
  given which side of ``epsilon`` ``u`` fell).
* **Same seed, same bits, whatever the batch.** Run ``i`` reads its own stretch of one
  SplitMix64 sequence (:func:`_splitmix64`; the sequence is seeded by ``SeedSequence(seed)``, and
  run ``i``'s stretch begins at its number ``i * 2**40``), and takes the same number of uniforms
  at every step; so its numbers depend on ``seed`` and ``i`` only, not on how many runs are
  batched with it nor on when it starts. ``first_run`` numbers the runs of a call from
  ``first_run`` on, so a long experiment can be cut into chunks (one per process) that give the
  runs of one big call. The streams are not those of the boxes (which draw from one generator
  per run in their own order), so a run here and the box's run with the same seed agree in
  distribution, not in bits.
* **A full batch.** At most :data:`_BATCH_ROWS` runs step together (their arrays stay in the
  CPU's caches); when runs finish, the next runs not started take their rows, so the batch stays
  full until the last runs.
* **The last few runs alone.** When only a few runs of a batch are still going (:data:`_TAIL_ROWS`;
  Figure 6.3's Sarsa runs with alpha = 1 have episodes of hundreds of steps and outlast the
  others by far), numpy's cost per call, paid at every step whatever the number of rows, is more
  than a run costs in plain Python; the control methods (but Double Q-learning) then finish each
  of them alone, from where the batch left it, with the same operations on the same doubles in
  the same order: the same bits (tested).
* **Results**: :class:`TDControlRuns` (``Q`` of shape ``(n_runs, n_states, n_actions)``)
  and :class:`TDPredictionRuns` (``V`` of shape ``(n_runs, n_states)``), with
  ``episode_returns`` (undiscounted) and ``episode_lengths`` of shape ``(n_runs, n_episodes)``;
  ``result.run(i)`` is run ``i`` as the box's result, and ``save``/``load`` go through
  ``.npz`` without pickle (:class:`sutton.results.NpzResult`).
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Iterator, NamedTuple

import numpy as np

from sutton import envs
from sutton.checks import check_gamma, check_positive_int, check_probability
from sutton.mdp import TabularMDP
from sutton.policies import greedy_policy, validate_policy
from sutton.results import NpzResult
from sutton.td import TDControlResult, TDPredictionResult

__all__ = [
    "sarsa_runs",
    "q_learning_runs",
    "expected_sarsa_runs",
    "double_q_learning_runs",
    "td0_prediction_runs",
    "constant_alpha_mc_prediction_runs",
    "TDControlRuns",
    "TDPredictionRuns",
]

#: Bytes of uniforms held at a time for all runs together (the block of steps shrinks as the batch grows).
_BLOCK_BYTES = 2**20
#: Runs stepped together at most (rows of the batch); a run that finishes leaves its row to the next run.
_BATCH_ROWS = 8192
#: No rows (an index).
_NO_ROWS = np.zeros(0, dtype=np.intp)
#: When this few runs of a batch are still going, each is finished alone in plain Python (:func:`_finish_one_by_one`).
_TAIL_ROWS = 24


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class TDControlRuns(NpzResult):
    """Result of the control methods run many at a time: one row per run.

    Attributes:
        Q: the learned action values, shape ``(n_runs, n_states, n_actions)``; ``-inf`` for
            actions a state does not have (for Double Q-learning, the mean ``(Q1 + Q2) / 2``, as
            :func:`sutton.td.double_q_learning` returns it).
        episode_returns: each run's sum of rewards of each episode, shape ``(n_runs, n_episodes)``.
        episode_lengths: each run's number of steps of each episode, shape ``(n_runs, n_episodes)``.
        action_mask: which actions each state has, shape ``(n_states, n_actions)``.
    """

    Q: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    action_mask: np.ndarray

    def run(self, i: int) -> TDControlResult:
        """Run ``i`` as the per-run box returns it (with its greedy ``policy``, ties to the lowest action)."""
        return TDControlResult(Q=self.Q[i], policy=greedy_policy(self.Q[i], self.action_mask),
                               episode_returns=self.episode_returns[i], episode_lengths=self.episode_lengths[i])


@dataclass(frozen=True)
class TDPredictionRuns(NpzResult):
    """Result of :func:`td0_prediction_runs` and :func:`constant_alpha_mc_prediction_runs`: one row per run.

    Attributes:
        V: the estimates of v_pi, shape ``(n_runs, n_states)``.
        episode_returns: each run's sum of rewards of each episode, shape ``(n_runs, n_episodes)``.
        episode_lengths: each run's number of steps of each episode, shape ``(n_runs, n_episodes)``.
        history: with ``record_every=m``, ``V`` after every ``m``-th episode,
            shape ``(n_runs, n_episodes // m + 1, n_states)`` (the first entry is ``V_init``); else ``None``.
    """

    V: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    history: np.ndarray | None = None

    def run(self, i: int) -> TDPredictionResult:
        """Run ``i`` as the per-run box returns it."""
        return TDPredictionResult(V=self.V[i], episode_returns=self.episode_returns[i],
                                  episode_lengths=self.episode_lengths[i])


# ---------------------------------------------------------------------------- the public functions
def sarsa_runs(mdp: TabularMDP, n_runs: int, alpha: float | np.ndarray = 0.5, gamma: float = 1.0,
                epsilon: float = 0.1, n_episodes: int = 500, seed: int | None = None,
                Q_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                first_run: int = 0) -> TDControlRuns:
    """§6.4's Sarsa (:func:`sutton.td.sarsa`), ``n_runs`` independent runs stepped together.

    Pseudocode (each row of the arrays is one run):

    1. Every run starts from ``Q_init`` and chooses its first A epsilon-greedily in Q(S, .).
    2. At each step, every run takes its A, observes R and S', chooses A' from S' the same
       way, and moves ``Q(S, A)`` towards ``R + gamma Q(S', A')`` (``R`` alone when the step
       terminates); then S, A become S', A'.
    3. A run whose episode ended (terminated or truncated) starts the next one at once, from
       a start state drawn from ``mdp.initial``, choosing its A from the updated Q; a run that
       has finished its ``n_episodes`` leaves the batch.

    Args:
        mdp: the model to learn on.
        n_runs: how many independent runs.
        alpha: the step size in (0, 1], or one per run (shape ``(n_runs,)``).
        gamma: discount rate in [0, 1].
        epsilon: the exploration rate in [0, 1].
        n_episodes: episodes per run.
        seed: the root of every run's generator (module docstring).
        Q_init: initial values: a number, an array ``(n_states, n_actions)`` for every run, or
            ``(n_runs, n_states, n_actions)``; zeros when omitted.
        max_episode_steps: truncate episodes after this many steps.
        first_run: the number of the first run (runs ``first_run .. first_run + n_runs - 1``).

    Returns:
        :class:`TDControlRuns`.

    Raises:
        TypeError: ``mdp`` is not a :class:`~sutton.mdp.TabularMDP`.
        ValueError: bad ``alpha`` (outside (0, 1], or not one per run), ``epsilon``, ``gamma``,
            ``n_runs``, ``n_episodes``, ``first_run`` or ``Q_init`` (the message names it).
        EndlessEpisodeError: an episode ran :data:`sutton.envs.MAX_EPISODE_STEPS` steps with no time limit.

    Example:
        >>> from sutton.models import cliff_walking
        >>> result = sarsa_runs(cliff_walking(), n_runs=4, alpha=0.5, n_episodes=100, seed=0)
        >>> result.Q.shape, result.episode_returns.shape
        ((4, 48, 4), (4, 100))
    """
    return _control("sarsa_runs", "sarsa", mdp, n_runs, alpha, gamma, epsilon, n_episodes, seed, Q_init,
                    max_episode_steps, first_run)


def q_learning_runs(mdp: TabularMDP, n_runs: int, alpha: float | np.ndarray = 0.5, gamma: float = 1.0,
                     epsilon: float = 0.1, n_episodes: int = 500, seed: int | None = None,
                     Q_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                     first_run: int = 0) -> TDControlRuns:
    """§6.5's Q-learning (:func:`sutton.td.q_learning`), ``n_runs`` independent runs stepped together.

    Pseudocode (each row of the arrays is one run):

    1. Every run starts from ``Q_init`` in a start state drawn from ``mdp.initial``.
    2. At each step, every run chooses A epsilon-greedily in Q(S, .), takes it, observes R
       and S', and moves ``Q(S, A)`` towards ``R + gamma max_a Q(S', a)`` (the max over the
       actions S' has; ``R`` alone when the step terminates); then S becomes S'.
    3. A run whose episode ended starts the next one at once; a run that has finished its
       ``n_episodes`` leaves the batch.

    The arguments, result and errors are :func:`sarsa_runs`'s.

    Example:
        >>> from sutton.models import cliff_walking
        >>> result = q_learning_runs(cliff_walking(), n_runs=3, alpha=np.array([0.1, 0.5, 1.0]), n_episodes=50, seed=0)
        >>> result.episode_lengths.shape
        (3, 50)
    """
    return _control("q_learning_runs", "q_learning", mdp, n_runs, alpha, gamma, epsilon, n_episodes, seed, Q_init,
                    max_episode_steps, first_run)


def expected_sarsa_runs(mdp: TabularMDP, n_runs: int, alpha: float | np.ndarray = 0.5, gamma: float = 1.0,
                         epsilon: float = 0.1, n_episodes: int = 500, seed: int | None = None,
                         Q_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                         first_run: int = 0) -> TDControlRuns:
    """§6.6's Expected Sarsa (:func:`sutton.td.expected_sarsa`), ``n_runs`` independent runs stepped together.

    Pseudocode (each row of the arrays is one run):

    1. Every run starts from ``Q_init`` in a start state drawn from ``mdp.initial``.
    2. At each step, every run chooses A epsilon-greedily in Q(S, .), takes it, observes R
       and S', and moves ``Q(S, A)`` towards ``R + gamma sum_a pi(a|S') Q(S', a)``, where pi is
       the epsilon-greedy policy of Q (the behaviour itself; over the actions S' has; ``R``
       alone when the step terminates); then S becomes S'.
    3. A run whose episode ended starts the next one at once; a run that has finished its
       ``n_episodes`` leaves the batch.

    The expectation is computed as the box computes it (epsilon times the mean of the row plus
    ``1 - epsilon`` times its max), in the same order of operations. The arguments, result and
    errors are :func:`sarsa_runs`'s.

    Example:
        >>> from sutton.models import cliff_walking
        >>> result = expected_sarsa_runs(cliff_walking(), n_runs=2, alpha=0.9, n_episodes=20, seed=0)
        >>> bool(np.all(result.episode_returns <= -13))
        True
    """
    return _control("expected_sarsa_runs", "expected_sarsa", mdp, n_runs, alpha, gamma, epsilon, n_episodes, seed,
                    Q_init, max_episode_steps, first_run)


def double_q_learning_runs(mdp: TabularMDP, n_runs: int, alpha: float | np.ndarray = 0.5, gamma: float = 1.0,
                            epsilon: float = 0.1, n_episodes: int = 500, seed: int | None = None,
                            Q_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                            first_run: int = 0) -> TDControlRuns:
    """§6.7's Double Q-learning (:func:`sutton.td.double_q_learning`), ``n_runs`` independent runs stepped together.

    Pseudocode (each row of the arrays is one run; Q1 and Q2 both start from ``Q_init``):

    1. Every run starts in a start state drawn from ``mdp.initial``.
    2. At each step, every run chooses A epsilon-greedily in ``Q1(S, .) + Q2(S, .)``, takes it,
       observes R and S', and flips a fair coin: on heads it moves ``Q1(S, A)`` towards
       ``R + gamma Q2(S', argmax_a Q1(S', a))``, on tails ``Q2(S, A)`` towards
       ``R + gamma Q1(S', argmax_a Q2(S', a))`` (``R`` alone when the step terminates; the
       argmax over the actions S' has, ties broken uniformly at random); then S becomes S'.
    3. A run whose episode ended starts the next one at once; a run that has finished its
       ``n_episodes`` leaves the batch.

    One uniform ``u`` per step makes the coin and the tie: heads when ``u < 1/2``, and the tie
    is broken by ``2u mod 1``. The result's ``Q`` is the mean ``(Q1 + Q2) / 2``. The arguments,
    result and errors are :func:`sarsa_runs`'s.

    Example:
        >>> from sutton.models import cliff_walking
        >>> double_q_learning_runs(cliff_walking(), n_runs=2, alpha=0.5, n_episodes=10, seed=0).Q.shape
        (2, 48, 4)
    """
    return _control("double_q_learning_runs", "double_q_learning", mdp, n_runs, alpha, gamma, epsilon, n_episodes,
                    seed, Q_init, max_episode_steps, first_run)


def td0_prediction_runs(mdp: TabularMDP, pi: np.ndarray, n_runs: int, alpha: float | np.ndarray = 0.1,
                         gamma: float = 1.0, n_episodes: int = 100, seed: int | None = None,
                         V_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                         first_run: int = 0, record_every: int | None = None) -> TDPredictionRuns:
    """§6.1's tabular TD(0) (:func:`sutton.td.td0_prediction`), ``n_runs`` independent runs stepped together.

    Pseudocode (each row of the arrays is one run):

    1. Every run starts from ``V_init`` in a start state drawn from ``mdp.initial``.
    2. At each step, every run takes the action pi gives in S, observes R and S', and moves
       ``V(S)`` towards ``R + gamma V(S')`` (``R`` alone when the step terminates); then S
       becomes S'.
    3. A run whose episode ended starts the next one at once; a run that has finished its
       ``n_episodes`` leaves the batch.

    Args:
        mdp: the model.
        pi: the policy to evaluate, shape ``(n_states, n_actions)`` (or one action per state),
            with no probability on an action a state lacks.
        n_runs: how many independent runs.
        alpha: the step size in (0, 1], or one per run (shape ``(n_runs,)``).
        gamma: discount rate in [0, 1].
        n_episodes: episodes per run.
        seed: the root of every run's generator (module docstring).
        V_init: initial values: a number, an array ``(n_states,)`` for every run, or
            ``(n_runs, n_states)``; zeros when omitted.
        max_episode_steps: truncate episodes after this many steps.
        first_run: the number of the first run (runs ``first_run .. first_run + n_runs - 1``).
        record_every: keep ``V`` after every ``record_every``-th episode (``history``).

    Returns:
        :class:`TDPredictionRuns`.

    Raises:
        TypeError, ValueError, EndlessEpisodeError: as :func:`sarsa_runs`, and a malformed ``pi``.

    Example:
        >>> from sutton.models import random_walk
        >>> mdp = random_walk()
        >>> result = td0_prediction_runs(mdp, mdp.uniform_policy(), n_runs=100, alpha=0.1, n_episodes=100,
        ...                               seed=0, V_init=0.5)
        >>> result.V.shape
        (100, 7)
    """
    return _prediction("td0_prediction_runs", "td0", mdp, pi, n_runs, alpha, gamma, n_episodes, seed, V_init,
                       max_episode_steps, first_run, record_every)


def constant_alpha_mc_prediction_runs(mdp: TabularMDP, pi: np.ndarray, n_runs: int, alpha: float | np.ndarray = 0.02,
                            gamma: float = 1.0, n_episodes: int = 100, seed: int | None = None,
                            V_init: float | np.ndarray | None = None, max_episode_steps: int | None = None,
                            first_run: int = 0, record_every: int | None = None) -> TDPredictionRuns:
    """Constant-alpha Monte Carlo (eq. 6.1, :func:`sutton.mc.constant_alpha_mc_prediction`), ``n_runs`` runs together.

    Pseudocode (each row of the arrays is one run):

    1. Every run starts from ``V_init`` and plays episodes following pi, all runs stepping together.
    2. When a run's episode ends, it walks the episode backwards from ``G = 0``, ``t = T-1``
       down to 0: ``G = gamma G + R_{t+1}`` and ``V(S_t) += alpha [G - V(S_t)]`` (every visit;
       a state visited twice is updated twice, the later visit first); then it starts its next
       episode.

    A truncated episode starts the walk from ``G = V(S_T)``, the estimate (before the walk) of
    the state where it was cut, as the per-run function does. The arguments, result and errors
    are :func:`td0_prediction_runs`'s.

    Example:
        >>> from sutton.models import random_walk
        >>> mdp = random_walk()
        >>> result = constant_alpha_mc_prediction_runs(mdp, mdp.uniform_policy(), n_runs=10, alpha=0.02, seed=0,
        ...                                            V_init=0.5)
        >>> bool(np.all((result.V[:, 1:-1] > 0) & (result.V[:, 1:-1] < 1)))
        True
    """
    return _prediction("constant_alpha_mc_prediction_runs", "mc", mdp, pi, n_runs, alpha, gamma, n_episodes, seed,
                       V_init, max_episode_steps, first_run, record_every)


# ---------------------------------------------------------------------------- the model as arrays
class _Model(NamedTuple):
    """The dynamics of a TabularMDP as padded arrays, sampled the way :class:`~sutton.mdp.TabularEnv` samples them."""

    n_states: int
    n_actions: int
    next_state: np.ndarray  # (S, A, K) the outcomes of (s, a), in the model's order
    reward: np.ndarray  # (S, A, K)
    terminated: np.ndarray  # (S, A, K)
    cumulative: np.ndarray | None  # (S, A, K) cumulative probabilities (inf for padding); None when deterministic
    start: int | None  # the start state when it is certain
    initial_cumulative: np.ndarray  # (n_states,)
    mask: np.ndarray  # (S, A)
    n_available: np.ndarray  # (S,)
    all_actions: bool  # every state has every action

    @classmethod
    def of(cls, mdp: TabularMDP, algorithm: str) -> _Model:
        if not isinstance(mdp, TabularMDP):
            raise TypeError(f"{algorithm} runs on a sutton.mdp.TabularMDP (a model, e.g. "
                            f"sutton.models.cliff_walking()), got {type(mdp).__name__}; for a gymnasium env use the "
                            "per-run functions of sutton.td")
        S, A = mdp.n_states, mdp.n_actions
        K = max(len(outcomes) for actions in mdp.transitions for outcomes in actions)
        next_state = np.zeros((S, A, K), dtype=np.intp)
        reward = np.zeros((S, A, K))
        terminated = np.zeros((S, A, K), dtype=bool)
        cumulative = np.full((S, A, K), np.inf)
        for s, actions in enumerate(mdp.transitions):
            for a, outcomes in enumerate(actions):
                n = len(outcomes)
                next_state[s, a, :n] = [o[1] for o in outcomes]
                reward[s, a, :n] = [o[2] for o in outcomes]
                terminated[s, a, :n] = [o[3] for o in outcomes]
                cumulative[s, a, :n] = np.cumsum([o[0] for o in outcomes])
        support = np.flatnonzero(mdp.initial > 0)
        return cls(S, A, next_state, reward, terminated, None if K == 1 else cumulative,
                   int(support[0]) if len(support) == 1 else None, np.cumsum(mdp.initial),
                   mdp.action_mask, mdp.action_mask.sum(axis=1), bool(mdp.action_mask.all()))

    def columns(self, first: int) -> tuple[int | None, int | None, int]:
        """``(outcome, start, width)``: the columns of the dynamics' uniforms from column ``first`` on (``None``: not
        drawn: a deterministic model's outcome, a certain start), and the width of a step's uniforms."""
        outcome = first if self.cumulative is not None else None
        start = first + (outcome is not None) if self.start is None else None
        return outcome, start, first + (outcome is not None) + (start is not None)

    def available(self, S: np.ndarray) -> np.ndarray | int:
        """How many actions each state of ``S`` has (one number when every state has them all)."""
        return self.n_actions if self.all_actions else self.n_available[S]

    def step(self, SA: np.ndarray, u: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(S', R, terminated)`` of every run from its ``SA = S * n_actions + A`` (``u``: one uniform per run, for
        a stochastic model)."""
        K = self.next_state.shape[2]
        i = SA * K if K > 1 else SA  # the first outcome of (S, A) in the flattened arrays
        if self.cumulative is not None:
            # The outcome number is how many cumulative probabilities are <= u (bisect_right, as TabularEnv draws it).
            cumulative = self.cumulative.reshape(-1, K)[i // K]
            k = np.minimum((cumulative <= u[:, None]).sum(axis=1), (cumulative < np.inf).sum(axis=1) - 1)
            i = i + k
        return self.next_state.reshape(-1).take(i), self.reward.reshape(-1).take(i), self.terminated.reshape(-1).take(i)

    def starts(self, u: np.ndarray | None) -> np.ndarray | int:
        """Start states, one per uniform of ``u`` (the start itself, a number that broadcasts, when it is certain)."""
        if self.start is not None:
            return self.start
        k = np.searchsorted(self.initial_cumulative, u, side="right")
        return np.minimum(k, self.n_states - 1).astype(np.intp)


# ---------------------------------------------------------------------------- each run's uniforms
#: SplitMix64's increment (the odd integer nearest 2**64 / golden ratio) and its two mixing multipliers.
_GAMMA, _MIX1, _MIX2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
#: Each run's share of the sequence: run ``i`` reads its numbers ``i * 2**40`` onwards.
_RUN_SPAN = 2**40


def _splitmix64(origin: np.ndarray, first: int, count: int) -> np.ndarray:
    """Numbers ``first .. first + count - 1`` of SplitMix64 streams, as doubles in [0, 1), shape ``(count, n)``.

    SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators", 2014):
    ``origin`` holds ``n`` streams' states; number ``j`` of a stream is its state plus ``(j + 1)
    gamma`` (mod 2**64) put through a fixed mixing bijection (two xor-shift-multiply rounds and a
    last xor-shift), and its top 53 bits make the double. Any number of a stream is computed
    directly, so the streams of all the runs, for many steps, are a handful of array operations.
    """
    z = np.arange(first + 1, first + count + 1, dtype=np.uint64)[:, None] * np.uint64(_GAMMA) + origin
    shifted = np.empty_like(z)
    for shift, multiplier in ((30, _MIX1), (27, _MIX2)):
        z ^= np.right_shift(z, np.uint64(shift), out=shifted)
        z *= np.uint64(multiplier)
    z ^= np.right_shift(z, np.uint64(31), out=shifted)
    z >>= np.uint64(11)
    return z * 2.0**-53  # (exact: z < 2**53)


class _Uniforms:
    """Each run's own stream of uniforms, drawn in blocks; every run takes ``width`` of them at every step.

    Run ``i`` (``first_run`` counted) reads the numbers ``i * 2**40`` onwards of the SplitMix64
    sequence seeded by ``SeedSequence(seed)`` (:func:`_splitmix64`): its own stretch of one
    sequence, so its stream depends on the seed and ``i`` only, and no two runs share a number (a
    run would need 2**40 of them). ``next()`` gives the ``(width, n_rows)`` uniforms of one step
    (row ``c``: every run's ``c``-th uniform of the step, contiguous, so the step's operations read
    them in order); ``keep(rows)`` drops the runs that left the batch; ``stream(i)`` continues row
    ``i``'s numbers alone.
    """

    def __init__(self, seed: int | None, first_run: int, n_runs: int, width: int) -> None:
        self.key = np.random.SeedSequence(seed).generate_state(1, np.uint64)[0]
        self.origin = self._origin(np.arange(first_run, first_run + n_runs))  # each row's state before its number 0
        self.width = max(1, width)
        self.steps = int(np.clip(_BLOCK_BYTES // (8 * self.width * n_runs), 16, 4096))
        self.drawn = 0  # each run's numbers drawn so far (the block holds the last steps * width of them)
        self._block = np.empty((0, self.width, n_runs))
        self._next = 0

    def next(self) -> np.ndarray:
        if self._next == len(self._block):
            count = self.steps * self.width
            self._block = _splitmix64(self.origin, self.drawn, count).reshape(self.steps, self.width, -1)
            self.drawn += count
            self._next = 0
        self._next += 1
        return self._block[self._next - 1]

    def _origin(self, runs: np.ndarray) -> np.ndarray:
        """The state of run ``runs``' streams before their number 0."""
        return runs.astype(np.uint64) * np.uint64(_RUN_SPAN * _GAMMA % 2**64) + self.key

    def restart(self, rows: np.ndarray, runs: np.ndarray) -> np.ndarray:
        """Rows ``rows`` start runs ``runs``: the ``(width, len(rows))`` uniforms of their first step, and from the
        next step on (the rest of the block too) their streams from their number ``width``."""
        origin = self._origin(runs)
        first = _splitmix64(origin, 0, self.width)
        position = self.drawn - (len(self._block) - self._next) * self.width  # the next step's first number
        self.origin[rows] = origin - np.uint64((position - self.width) * _GAMMA % 2**64)  # (mod 2**64)
        if self._next < len(self._block):
            rest = _splitmix64(self.origin[rows], position, (len(self._block) - self._next) * self.width)
            self._block[self._next:, :, rows] = rest.reshape(-1, self.width, rows.size)
        return first

    def keep(self, rows: np.ndarray) -> None:
        self.origin = self.origin[rows]
        self._block = self._block[self._next:, :, rows]  # (the steps not taken yet)
        self._next = 0

    def stream(self, i: int) -> Iterator[list]:
        """Row ``i``'s uniforms not taken yet, in its stream's order, block after block (for :func:`_finish_run`)."""
        yield self._block[self._next:, :, i].reshape(-1).tolist()
        count = self.steps * self.width
        for first in itertools.count(self.drawn, count):
            yield _splitmix64(self.origin[i:i + 1], first, count).reshape(-1).tolist()


# ---------------------------------------------------------------------------- argument checks
def _checked(algorithm: str, mdp: TabularMDP, n_runs, alpha, gamma, n_episodes, max_episode_steps, first_run):
    """The checks every function here makes: ``(model, n_runs, alpha (one per run), gamma, n_episodes, limit)``."""
    model = _Model.of(mdp, algorithm)
    n_runs = check_positive_int(n_runs, "n_runs")
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    gamma = check_gamma(gamma)
    if isinstance(first_run, bool) or not isinstance(first_run, (int, np.integer)) or first_run < 0:
        raise ValueError(f"first_run must be a run number >= 0, got {first_run!r}")
    alphas = np.array(alpha, dtype=float)
    if alphas.ndim == 0:
        alphas = np.full(n_runs, float(alphas))
    if alphas.shape != (n_runs,):
        raise ValueError(f"alpha must be a number or one step size per run, shape ({n_runs},); "
                         f"got shape {alphas.shape}")
    if not np.all((alphas > 0) & (alphas <= 1)):
        raise ValueError(f"alpha must be in (0, 1], got {alphas[~((alphas > 0) & (alphas <= 1))][0]}")
    if max_episode_steps is not None:
        max_episode_steps = check_positive_int(max_episode_steps, "max_episode_steps")
    return model, n_runs, alphas, gamma, n_episodes, max_episode_steps


def _initial_table(values, shape: tuple, n_runs: int, name: str) -> np.ndarray:
    """``(n_runs, *shape)`` initial values from a number, one table for every run, or one per run (read only: a
    broadcast view when every run starts from the same table)."""
    table = np.zeros(shape) if values is None else np.array(values, dtype=float)
    if table.ndim == 0 or table.shape == shape:
        table = np.broadcast_to(table, (n_runs, *shape))
    if table.shape != (n_runs, *shape):
        raise ValueError(f"initial {name} must be a number or have shape {shape} or {(n_runs, *shape)}, "
                         f"got shape {table.shape}")
    if not np.all(np.isfinite(table)):
        raise ValueError(f"initial {name} has NaN or infinite entries")
    return table


# ---------------------------------------------------------------------------- the control engine
def _epsilon_greedy(q: np.ndarray, u: np.ndarray, epsilon: float, n_available: np.ndarray | int,
                    best: np.ndarray | None = None) -> np.ndarray:
    """One epsilon-greedy action per row of ``q`` (``-inf`` for missing actions), one uniform ``u`` per row.

    ``u < epsilon``: explore, action ``floor(u / epsilon * n_available)``; otherwise the
    ``floor((u - epsilon) / (1 - epsilon) * k)``-th of the ``k`` actions tied for the max
    (:func:`_greedy_ties`; ``best``: the rows' maxima when the caller has them). The tied and the
    exploring rows are subsets (a tenth of them for epsilon = 0.1).
    """
    A, tied, n, kth = _greedy_ties(q, best)
    if tied.size:
        v = (u[tied] - epsilon) / (1.0 - epsilon) if epsilon < 1 else u[tied]
        A[tied] = kth(np.minimum((v * n).astype(np.intp), n - 1))
    if epsilon > 0:
        explore = (u < epsilon).nonzero()[0]  # (nonzero: a little faster than flatnonzero)
        n = n_available[explore] if isinstance(n_available, np.ndarray) else n_available
        A[explore] = np.minimum((u[explore] / epsilon * n).astype(np.intp), n - 1)
    return A


class _TieTables(NamedTuple):
    """For every set of tied actions, a bit pattern of ``width`` bits: its first action, its size, whether it has
    more than one action, its j-th action (at ``code * width + j``); and the multiplier that reads the pattern."""

    width: int
    first: np.ndarray
    count: np.ndarray
    multi: np.ndarray
    kth: np.ndarray
    kind: type
    magic: np.unsignedinteger
    shift: np.unsignedinteger


@lru_cache(maxsize=None)
def _tie_tables(width: int) -> _TieTables:
    """The :class:`_TieTables` of ``width`` (4 or 8) actions."""
    codes = np.arange(2**width)
    bits = (codes[:, None] >> np.arange(width)) & 1
    first = np.where(bits.any(axis=1), bits.argmax(axis=1), 0).astype(np.intp)
    kth = np.zeros((2**width, width), dtype=np.intp)
    for code, row in enumerate(bits):
        actions = np.flatnonzero(row)
        kth[code, :len(actions)] = actions
    count = bits.sum(axis=1).astype(np.intp)
    kind, shift = (np.uint32, 24) if width == 4 else (np.uint64, 56)
    magic = kind(sum(1 << (shift - 7 * j) for j in range(width)))
    return _TieTables(width, first, count, count > 1, kth.reshape(-1), kind, magic, kind(shift))


def _greedy_ties(q: np.ndarray, best: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          Callable[[np.ndarray], np.ndarray]]:
    """``(first, tied, n, kth)``: each row's first greedy action; the rows where ``n > 1`` actions tie
    for the max, and their ``n``; ``kth(j)``, the ``j``-th (from 0) tied action of each of those rows.

    With at most 8 actions the tied actions of a row are read as one number: the booleans
    ``q == max`` are 4 or 8 bytes of 0 and 1, which one multiplication gathers into the top byte
    (each byte's bit lands at its own place, with no carries), and small tables give the rest.
    numpy reduces along a short last axis slowly; this is a few operations per row.
    """
    n_rows, n_A = q.shape
    if best is None:
        best = _row_max(q)
    if n_A > 8:
        ties = q == best[:, None]
        n_ties = ties.sum(axis=1)
        tied = np.flatnonzero(n_ties > 1)
        return (ties.argmax(axis=1), tied, n_ties[tied],
                lambda j: (ties[tied].cumsum(axis=1) > j[:, None]).argmax(1))
    tables = _tie_tables(4 if n_A <= 4 else 8)
    width = tables.width
    if n_A == width and q.flags.c_contiguous:
        ties = (q.reshape(-1) == best.repeat(n_A)).reshape(n_rows, n_A)  # (faster than broadcasting best[:, None])
    else:
        ties = np.zeros((n_rows, width), dtype=bool)
        ties[:, :n_A] = q == best[:, None]
    code = ties.view(tables.kind).reshape(-1) * tables.magic
    code >>= tables.shift
    code = code.astype(np.intp)
    tied = tables.multi.take(code).nonzero()[0]
    code_tied = code[tied]
    return tables.first.take(code), tied, tables.count.take(code_tied), lambda j: tables.kth.take(code_tied * width + j)


def _row_max(q: np.ndarray) -> np.ndarray:
    """The max of each row of ``q`` (column by column)."""
    if q.shape[1] == 1:
        return q[:, 0].copy()
    best = np.maximum(q[:, 0], q[:, 1])
    for a in range(2, q.shape[1]):
        np.maximum(best, q[:, a], out=best)
    return best


def _row_sum(q: np.ndarray) -> np.ndarray:
    """The sum of each row, column by column from the left (the order of Python's ``sum`` in the box)."""
    total = q[:, 0].copy()
    for b in range(1, q.shape[1]):
        total += q[:, b]
    return total


def _expected_value(q: np.ndarray, epsilon: float, model: _Model, S: np.ndarray,
                    best: np.ndarray | None = None) -> np.ndarray:
    """``sum_a pi(a|S) Q(S, a)`` for the epsilon-greedy pi of each row, in the box's order of operations (``best``:
    the rows' maxima, when the caller has them)."""
    if model.all_actions:
        explore = epsilon / q.shape[1] * _row_sum(q)
    else:
        explore = epsilon * _row_sum(np.where(model.mask[S], q, 0.0)) / model.n_available[S]
    return explore + (1.0 - epsilon) * (_row_max(q) if best is None else best)


def _control(algorithm: str, method: str, mdp, n_runs, alpha, gamma, epsilon, n_episodes, seed, Q_init,
             max_episode_steps, first_run) -> TDControlRuns:
    """The checks and the outputs; the runs go through :func:`_control_runs`."""
    model, n_runs, alpha, gamma, n_episodes, limit = _checked(algorithm, mdp, n_runs, alpha, gamma, n_episodes,
                                                              max_episode_steps, first_run)
    epsilon = check_probability(epsilon, "epsilon")
    Q = _initial_table(Q_init, (model.n_states, model.n_actions), n_runs, "Q")
    if Q.strides[0] == 0:  # every run starts from one table: masked once, still a view
        Q_start = np.broadcast_to(np.where(model.mask, Q[0], -np.inf), Q.shape)
    else:
        Q_start = np.where(model.mask, Q, -np.inf)
    Q_out = np.empty(Q.shape)  # (each run's row is written when it finishes)
    returns = np.zeros((n_runs, n_episodes))
    lengths = np.zeros((n_runs, n_episodes), dtype=np.int64)
    _control_runs(algorithm, method, model, Q_start, Q_out, alpha, gamma, epsilon, n_episodes, limit, seed,
                  first_run, returns, lengths)
    return TDControlRuns(Q=Q_out, episode_returns=returns, episode_lengths=lengths,
                                action_mask=model.mask.copy())


class _Runs:
    """The bookkeeping of the runs in a batch: each row's run, episodes finished, steps and return of its episode.

    The batch has ``n_rows`` rows for ``n_runs`` runs (the first ``n_rows`` runs start at once).
    :meth:`step` counts one step of every row, applies the time limit (or raises the endless-episode
    error), and records the episodes that ended in ``returns`` and ``lengths``; :meth:`refill`
    gives rows of finished runs to the next runs not started yet; :meth:`compact` drops the rows
    whose runs have finished all their episodes once they are a quarter of the batch (until then
    they keep stepping, unrecorded: cheaper than copying the arrays at every end).
    """

    def __init__(self, algorithm: str, n_runs: int, n_episodes: int, limit: int | None, returns: np.ndarray,
                 lengths: np.ndarray, n_rows: int | None = None) -> None:
        n_rows = n_runs if n_rows is None else n_rows
        self.algorithm, self.n_episodes, self.limit = algorithm, n_episodes, limit
        self.returns, self.lengths = returns, lengths
        self._flat = returns.reshape(-1), lengths.reshape(-1)  # (views: the arrays are C-contiguous rows)
        assert all(np.shares_memory(flat, whole) for flat, whole in zip(self._flat, (returns, lengths)))
        self.endless = envs.MAX_EPISODE_STEPS  # read when the function runs (the tests lower it)
        self.rows = np.arange(n_rows)  # the run of each row
        self.k = np.zeros(n_rows, dtype=np.int64)  # episodes finished
        self.t = np.zeros(n_rows, dtype=np.int64)  # steps of the current episode
        self.G = np.zeros(n_rows)  # its sum of rewards
        self.safe = 0  # steps to go before an episode can reach the endless limit (t.max() is read only then)
        self.remaining = n_runs  # the runs that have not finished their episodes (started or not)
        self.started = n_rows  # the runs started so far
        self.n_runs = n_runs
        self.refill_rows = max(1, n_rows // 64)  # rows of finished runs that wait before the next runs take them
        self._idle: list[np.ndarray] = []
        self._n_idle = 0

    def step(self, R: np.ndarray, terminated: np.ndarray) -> np.ndarray | None:
        """Count a step with rewards ``R``; the rows whose episode ended (terminated or truncated), or ``None``."""
        t, k = self.t, self.k
        t += 1
        self.G += R
        if self.limit is None:
            self.safe -= 1
            if self.safe <= 0:  # no t grows by more than 1 a step: t.max() reaches the limit no sooner than this
                longest = int(t.max())
                if longest >= self.endless:
                    raise envs.EndlessEpisodeError(self.algorithm, longest)
                self.safe = self.endless - longest
            ended = terminated
        else:
            ended = terminated | (t >= self.limit)
        e = ended.nonzero()[0]
        if not e.size:
            return None
        k_e, t_e = k[e], t[e]
        record, k_record, t_record = e, k_e, t_e
        if self.rows.size > self.remaining - (self.n_runs - self.started):  # rows of finished runs: not recorded
            going = k_e < self.n_episodes
            record, k_record, t_record = e[going], k_e[going], t_e[going]
        where = self.rows[record] * self.n_episodes + k_record  # (run, episode) in the flattened arrays
        self._flat[0][where] = self.G[record]
        self._flat[1][where] = t_record
        k[e] = k_e + 1
        self.G[e] = 0.0
        self.t_ended = t_e  # the lengths of the episodes that just ended, row by row of e
        t[e] = 0
        return e

    def terminated(self, e: np.ndarray | None, terminated: np.ndarray) -> np.ndarray:
        """The rows among ``e`` (those whose episode ended, or None) whose episode terminated."""
        if e is None:
            return _NO_ROWS
        return e if self.limit is None else e[terminated[e]]  # (with no time limit every end is a termination)

    def truncated(self, e: np.ndarray | None, terminated: np.ndarray) -> np.ndarray:
        """The rows among ``e`` (those whose episode ended, or None) whose episode was cut by the time limit."""
        if e is None or self.limit is None:
            return _NO_ROWS
        return e[~terminated[e]]

    def finished(self, e: np.ndarray) -> np.ndarray:
        """The rows among ``e`` that have just finished their last episode."""
        finished = e[self.k[e] == self.n_episodes]
        self.remaining -= finished.size
        return finished

    def refill(self, finished: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, runs)``: the rows where the next runs start now (none most of the time), and those runs.

        The rows of ``finished`` runs wait (stepping, unrecorded) until :attr:`refill_rows` of them
        do, while runs are left to start: starting runs costs a few dozen numpy calls whatever their
        number, so it is done for many rows at once (a wait of under 1/64 of the batch).
        """
        if finished.size and self.started < self.n_runs:
            self._idle.append(finished)
            self._n_idle += finished.size
        if self._n_idle < self.refill_rows:
            return finished[:0], finished[:0]
        rows = np.concatenate(self._idle)
        runs = np.arange(self.started, min(self.n_runs, self.started + rows.size))
        rows, self._idle, self._n_idle = rows[:runs.size], [], 0  # (rows beyond the last run stay: compact drops them)
        self.started += runs.size
        self.rows[rows], self.k[rows], self.t[rows], self.G[rows] = runs, 0, 0, 0.0
        return rows, runs

    def compact(self) -> np.ndarray | None:
        """The rows to keep when the finished runs are a quarter of the batch (its own arrays cut), else ``None``."""
        going = self.remaining - (self.n_runs - self.started)  # the rows whose runs have episodes to go
        if (self.rows.size - going) * 4 < self.rows.size:
            return None
        done = self.k >= self.n_episodes
        keep = np.flatnonzero(~done)
        self.rows, self.k, self.t, self.G = self.rows[keep], self.k[keep], self.t[keep], self.G[keep]
        return keep


def _double_q_target(tables: np.ndarray, index_next: np.ndarray, cell: np.ndarray, coin: np.ndarray,
                     n_available: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Double Q-learning's ``(value of S', Q(S, A) of the table updated, heads)`` for every row.

    Heads (``coin < 1/2``) updates Q1 with ``Q2(S', argmax_a Q1(S', a))``, tails Q2 with
    ``Q1(S', argmax_a Q2(S', a))``; the argmax breaks ties with ``2 coin mod 1``.
    """
    n_A = tables[0].shape[2]
    heads = coin < 0.5
    q1, q2 = (np.take(Q.reshape(-1, n_A), index_next, axis=0) for Q in tables)
    chooser, valuer = np.where(heads[:, None], q1, q2), np.where(heads[:, None], q2, q1)
    A_star = _epsilon_greedy(chooser, 2.0 * coin % 1.0, 0.0, n_available)
    value_next = valuer.reshape(-1)[np.arange(len(coin)) * n_A + A_star]
    old = np.where(heads, np.take(tables[0].reshape(-1), cell), np.take(tables[1].reshape(-1), cell))
    return value_next, old, heads


def _control_runs(algorithm: str, method: str, model: _Model, Q_start: np.ndarray, Q_out: np.ndarray,
                  alpha: np.ndarray, gamma: float, epsilon: float, n_episodes: int, limit: int | None, seed,
                  first_run: int, returns: np.ndarray, lengths: np.ndarray) -> None:
    """The control boxes for runs starting from the tables ``Q_start``; their learned tables into ``Q_out``.

    Each row of the arrays is one run; the batch has at most :data:`_BATCH_ROWS` rows, and when a
    row's run has finished its episodes the next run not started yet takes the row (its table,
    step size and uniforms), so the batch stays full until the last runs. ``q`` holds every
    run's row ``Q(S, .)`` of its current state (for Double Q-learning, ``Q1(S, .) + Q2(S, .)``),
    carried from the step before: the target's row ``Q(S', .)`` becomes it, patched where the
    update changed it (when S' = S); so ``Q(S, A)`` is read from ``q``, not from the tables (Sarsa
    reads ``Q(S, A)`` from the tables, and patches ``q`` only where it chooses again). The
    tables keep a table per row of the full batch (``slot``): dropping rows at the end cuts the
    step's arrays only (``offset`` points each row at its table).
    """
    n_runs, n_S, n_A = Q_start.shape
    n_rows = min(n_runs, _BATCH_ROWS)
    sarsa, double = method == "sarsa", method == "double_q_learning"
    tables = np.repeat(Q_start[None, :n_rows], 1 + double, axis=0)  # Q (Q1 and Q2) of each row's run
    # The uniforms of a step: the choice; the coin (Double Q); Sarsa's A of a new episode after a truncation;
    # then the dynamics'.
    restart_column = 1 if (sarsa and limit is not None) else 0
    outcome_column, start_column, width = model.columns(1 + double + restart_column)
    uniforms = _Uniforms(seed, first_run, n_rows, width)
    runs = _Runs(algorithm, n_runs, n_episodes, limit, returns, lengths, n_rows)
    alpha_of_run, alpha = alpha, alpha[:n_rows].copy()
    slot = np.arange(n_rows)  # each row's table
    offset = slot * n_S  # row r's Q(s, .): row offset[r] + s of the tables as (-1, n_A)
    base = offset * n_A  # row r's Q(s, a): entry base[r] + s * n_A + a of the flattened tables

    def rows_of(S: np.ndarray, which: np.ndarray | slice = slice(None)) -> np.ndarray:
        """``Q(S, .)`` of the rows ``which`` (the sum of both tables for Double Q-learning)."""
        found = [Q.reshape(-1, n_A).take(offset[which] + S, axis=0) for Q in tables]
        return found[0] if len(found) == 1 else found[0] + found[1]

    def begin(rows: np.ndarray, first: np.ndarray) -> None:
        """The ``rows`` start their runs, with their first uniforms ``first``: a start state, Q there, and Sarsa's A."""
        S[rows] = model.starts(None if start_column is None else first[start_column])
        q[rows] = rows_of(S[rows], rows)
        if best is not None:
            best[rows] = _row_max(q[rows])
        if sarsa:  # Choose A from S using the policy derived from Q (epsilon-greedy)
            A[rows] = _epsilon_greedy(q[rows], first[0], epsilon, model.available(S[rows]))

    S, q, A = np.empty(n_rows, dtype=np.intp), np.empty((n_rows, n_A)), np.empty(n_rows, dtype=np.intp)
    row_start = np.arange(n_rows) * n_A  # row r's q(a) is entry row_start[r] + a of q flattened
    best = None  # Q-learning and Expected Sarsa: the max of each row of q, found for the target of the step before
    A_after = None  # Sarsa: each row's A', chosen at each step
    begin(slot, uniforms.next())
    while runs.rows.size:
        u = uniforms.next()
        if not sarsa:  # Choose A from S using the policy derived from Q (Q1 + Q2 for Double Q-learning)
            A = _epsilon_greedy(q, u[0], epsilon, model.available(S), best)
        SA = S * n_A + A
        cell = base + SA  # Q(S, A) of each row in the flattened tables
        # Take action A, observe R, S'
        S_next, R, terminated = model.step(SA, None if outcome_column is None else u[outcome_column])
        e = runs.step(R, terminated)  # the rows whose episode ended (recorded); they start the next one below
        # Where each run is next: S', or the start of its next episode; and Q there (before the update)
        S_after, u_choice = _where_next(S_next, e, u, model, start_column, restart_column,
                                        in_place=limit is None and not double)  # (S' is read below only then)
        q_after = rows_of(S_after)
        if sarsa:  # Choose A' from S' using the policy derived from Q (A of the next episode where one ended)
            A_after = _epsilon_greedy(q_after, u_choice, epsilon, model.available(S_after))
        # The value of S' in the target: read in Q(S', .), which is q_after except where an episode was truncated
        if double:
            value_next, old, heads = _double_q_target(tables, offset + S_next, cell, u[1],
                                                      model.available(S_next))
        else:
            old, value_next, best = _old_and_next(method, tables[0], cell, q, q_after, A, A_after, row_start,
                                                  epsilon, model, S_after)
            cut = runs.truncated(e, terminated)
            if cut.size:  # truncated: the target still needs S' (and Sarsa an A' there)
                value_next = _truncated(method, value_next, cut, rows_of(S_next[cut], cut), u[0, cut], epsilon,
                                        model, S_next[cut])
        # Q(S, A) <- Q(S, A) + alpha [target - Q(S, A)], target = R (S' terminal) or R + gamma value(S')
        target = R + (value_next if gamma == 1.0 else gamma * value_next)  # (1 x = x)
        terminal = runs.terminated(e, terminated)
        target[terminal] = R[terminal]
        new = np.subtract(target, old, out=target)  # (in place: old + alpha (target - old), the same doubles)
        new *= alpha
        new += old
        _write(tables, cell, new, heads if double else None)
        # Q(S_after, .) changed where S_after = S; a new episode's A is chosen from the updated Q
        if sarsa:
            _sarsa_again(q_after, A, A_after, e, S, new, u_choice, epsilon, model, S_after)
        else:
            same = (S_after == S).nonzero()[0]  # (hardly ever empty in a large batch)
            _patch(q_after, best, same, A[same], new[same] if not double else
                   np.take(tables[0].reshape(-1), cell[same]) + np.take(tables[1].reshape(-1), cell[same]))
        # S <- S' (and A <- A')
        S, q = S_after, q_after
        A = A_after if sarsa else A
        if e is None:
            continue
        finished = runs.finished(e)
        _record_finished(Q_out, tables, runs, slot, finished)
        rows, started = runs.refill(finished)
        if rows.size:  # the next runs take the rows of finished ones: their initial Q, step size and uniforms
            tables[:, slot[rows]] = Q_start[started]
            alpha[rows] = alpha_of_run[started]
            begin(rows, uniforms.restart(rows, first_run + started))
        if runs.remaining <= _TAIL_ROWS and runs.started == n_runs and not double:  # the last few runs: each alone
            _finish_one_by_one(method, model, tables[0], slot, S, A if sarsa else None, runs, uniforms, alpha, gamma,
                               epsilon, limit, Q_out, (outcome_column, start_column, restart_column))
            return
        keep = runs.compact()
        if keep is not None:  # drop the finished runs from the batch (the tables stay: slot indexes them by row)
            alpha, S, q, A, slot = alpha[keep], S[keep], q[keep], A[keep], slot[keep]  # (A: Sarsa's next action)
            best = None if best is None else best[keep]
            row_start = row_start[:keep.size]
            offset = slot * n_S
            base = offset * n_A
            uniforms.keep(keep)


def _old_and_next(method: str, Q: np.ndarray, cell: np.ndarray, q: np.ndarray, q_after: np.ndarray, A: np.ndarray,
                  A_after: np.ndarray | None, row_start: np.ndarray, epsilon: float, model: _Model,
                  S_after: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(Q(S, A), the value of S' in the target, the max of each row of q_after)`` of every row, from the rows
    ``q = Q(S, .)`` and ``q_after = Q(S', .)`` (Sarsa: ``Q(S, A)`` from the table ``Q`` at ``cell``, and the value
    ``Q(S', A')``; it needs no max)."""
    if method == "sarsa":
        return Q.reshape(-1).take(cell), q_after.reshape(-1).take(row_start + A_after), None
    best = _row_max(q_after)  # (the next step's choice needs it too)
    return q.reshape(-1).take(row_start + A), _value(method, q_after, None, epsilon, model, S_after, best), best


def _truncated(method: str, value_next: np.ndarray, cut: np.ndarray, q_cut: np.ndarray, u_cut: np.ndarray,
               epsilon: float, model: _Model, S_cut: np.ndarray) -> np.ndarray:
    """``value_next`` with the value of S' of the ``cut`` rows (truncated: the next state is a new episode's start,
    the target's S' is where the episode was cut), from their rows ``q_cut = Q(S', .)`` (Sarsa: A' chosen there)."""
    A_cut = _epsilon_greedy(q_cut, u_cut, epsilon, model.available(S_cut)) if method == "sarsa" else None
    value_next = value_next.copy()  # (for Q-learning it is best, which the next step needs)
    value_next[cut] = _value(method, q_cut, A_cut, epsilon, model, S_cut)
    return value_next


def _write(tables: np.ndarray, cell: np.ndarray, new: np.ndarray, heads: np.ndarray | None) -> None:
    """Each row's updated ``Q(S, A)`` into its table (Double Q-learning: Q1 where ``heads``, else Q2)."""
    if heads is None:
        tables[0].reshape(-1)[cell] = new
    else:
        tables[0].reshape(-1)[cell[heads]] = new[heads]
        tables[1].reshape(-1)[cell[~heads]] = new[~heads]


def _sarsa_again(q_after: np.ndarray, A: np.ndarray, A_after: np.ndarray, e: np.ndarray | None, S: np.ndarray,
                 new: np.ndarray, u_choice: np.ndarray, epsilon: float, model: _Model, S_after: np.ndarray) -> None:
    """Sarsa's rows among ``e`` (those whose episode ended, or None) that start the next episode in the state S they
    left (S_after = S): the update changed their row of ``q_after``, so they choose their A again, from the row
    updated. (Sarsa reads ``q_after`` for nothing else: the other rows are left.)"""
    if e is None:
        return
    again = e[S_after[e] == S[e]]
    if again.size:
        _patch(q_after, None, again, A[again], new[again])
        A_after[again] = _epsilon_greedy(q_after[again], u_choice[again], epsilon, model.available(S_after[again]))


def _patch(q: np.ndarray, best: np.ndarray | None, rows: np.ndarray, A: np.ndarray, values: np.ndarray) -> None:
    """Entry ``A`` of the ``rows`` of ``q`` becomes ``values`` (and ``best``, the rows' maxima, follows)."""
    q.reshape(-1)[rows * q.shape[1] + A] = values
    if best is not None:
        best[rows] = _row_max(q[rows])


def _record_finished(Q_out: np.ndarray, tables: np.ndarray, runs: _Runs, slot: np.ndarray,
                     finished: np.ndarray) -> None:
    """The learned Q of the rows ``finished`` into ``Q_out`` (for Double Q-learning the mean of both tables)."""
    if finished.size:
        which = slot[finished]
        Q_out[runs.rows[finished]] = tables[0][which] if len(tables) == 1 else (tables[0][which] + tables[1][which]) / 2


class _OneRun:
    """One run's steps in plain Python: the model as lists, and the engine's choices for one row, with the same bits.

    A few runs left stepping together (Figure 6.3's Sarsa with alpha = 1 has episodes of
    hundreds of steps) pay numpy's cost per call at every step; a run alone in plain Python is
    cheaper. Every method here makes the same operations on the same doubles in the same order
    as its array version (``tests/test_td_batch.py`` checks the bits).
    """

    def __init__(self, method: str, model: _Model, epsilon: float) -> None:
        self.method, self.model, self.epsilon = method, model, epsilon
        self.n_A, self.K = model.n_actions, model.next_state.shape[2]
        self.next_state, self.reward = model.next_state.reshape(-1).tolist(), model.reward.reshape(-1).tolist()
        self.terminated = model.terminated.reshape(-1).tolist()
        stochastic = model.cumulative is not None
        self.cumulative = model.cumulative.reshape(-1, self.K).tolist() if stochastic else None
        self.n_outcomes = (model.cumulative < np.inf).sum(axis=2).reshape(-1).tolist() if stochastic else None
        self.available, self.mask = model.n_available.tolist(), model.mask.tolist()
        self.initial = model.initial_cumulative.tolist()

    def choose(self, q: list, u: float, n: int) -> int:
        """:func:`_epsilon_greedy` for one row ``q`` of a state with ``n`` actions."""
        epsilon, best = self.epsilon, max(q)
        tied = [a for a in range(self.n_A) if q[a] == best]
        a = tied[0]
        if len(tied) > 1:
            v = (u - epsilon) / (1.0 - epsilon) if epsilon < 1 else u
            a = tied[min(int(v * len(tied)), len(tied) - 1)]
        if u < epsilon:
            a = min(int(u / epsilon * n), n - 1)
        return a

    def value(self, q: list, s: int, u: float) -> tuple[float, int]:
        """The value of S' = ``s`` in the target (:func:`_value`, from its row ``q``) and Sarsa's A' (by ``u``)."""
        if self.method == "sarsa":
            a = self.choose(q, u, self.available[s])
            return q[a], a
        if self.method == "q_learning":
            return max(q), -1
        epsilon, n_A, mask = self.epsilon, self.n_A, self.mask[s]  # Expected Sarsa: _expected_value's order
        if self.model.all_actions:
            total = q[0]
            for b in range(1, n_A):
                total += q[b]
            explore = epsilon / n_A * total
        else:
            total = q[0] if mask[0] else 0.0
            for b in range(1, n_A):
                total += q[b] if mask[b] else 0.0
            explore = epsilon * total / self.available[s]
        return explore + (1.0 - epsilon) * max(q), -1

    def step(self, s: int, a: int, u: float | None) -> tuple[int, float, bool]:
        """:meth:`_Model.step` for one run."""
        j = (s * self.n_A + a) * self.K
        if self.cumulative is not None:
            i = j // self.K
            j += min(bisect.bisect_right(self.cumulative[i], u), self.n_outcomes[i] - 1)
        return self.next_state[j], self.reward[j], self.terminated[j]

    def start(self, u: float | None) -> int:
        """:meth:`_Model.starts` for one run."""
        if self.model.start is not None:
            return self.model.start
        return min(bisect.bisect_right(self.initial, u), self.model.n_states - 1)


def _finish_one_by_one(method: str, model: _Model, Q: np.ndarray, slot: np.ndarray, S: np.ndarray,
                       A: np.ndarray | None, runs: _Runs, uniforms: _Uniforms, alpha: np.ndarray, gamma: float,
                       epsilon: float, limit: int | None, Q_out: np.ndarray,
                       columns: tuple[int | None, int | None, int]) -> None:
    """The runs of the batch still going, each finished alone by :class:`_OneRun`, from where the batch left it
    (``slot``: each row's table in ``Q``)."""
    one = _OneRun(method, model, epsilon)
    for i in np.flatnonzero(runs.k < runs.n_episodes).tolist():
        Q_out[runs.rows[i]] = _finish_run(one, Q[slot[i]].tolist(), int(S[i]), -1 if A is None else int(A[i]), i,
                                          runs, uniforms, float(alpha[i]), gamma, limit, columns)


def _finish_run(one: _OneRun, Q: list, S: int, A: int, i: int, runs: _Runs, uniforms: _Uniforms, alpha: float,
                gamma: float, limit: int | None, columns: tuple[int | None, int | None, int]) -> list:
    """Row ``i``'s run to its last episode: :func:`_control_runs`'s loop for one run (its Q is returned, recorded)."""
    outcome_column, start_column, restart_column = columns
    sarsa, run = one.method == "sarsa", int(runs.rows[i])
    t, G, k = int(runs.t[i]), float(runs.G[i]), int(runs.k[i])
    width, blocks = uniforms.width, uniforms.stream(i)
    position, stream = 0, next(blocks)
    while k < runs.n_episodes:
        if position == len(stream):  # the next block of this run's uniforms
            position, stream = 0, next(blocks)
        u = stream[position:position + width]
        position += width
        q = Q[S]
        if not sarsa:  # Choose A from S using the policy derived from Q (epsilon-greedy)
            A = one.choose(q, u[0], one.available[S])
        # Take action A, observe R, S'
        S_next, R, terminated = one.step(S, A, None if outcome_column is None else u[outcome_column])
        t, G = t + 1, G + R
        if limit is None and t >= runs.endless:
            raise envs.EndlessEpisodeError(runs.algorithm, t)
        ended = terminated or (limit is not None and t >= limit)
        S_after, u_choice = S_next, u[0]
        if ended:  # recorded; the next episode starts at once
            runs.returns[run, k], runs.lengths[run, k] = G, t
            k, G, t = k + 1, 0.0, 0
            S_after = one.start(None if start_column is None else u[start_column])
            u_choice = u[restart_column] if restart_column else u_choice
        value_next, A_after = one.value(Q[S_after], S_after, u_choice)  # (Sarsa: A' chosen before the update)
        if ended and not terminated:  # truncated: the target still needs S' (and Sarsa an A' there)
            value_next = one.value(Q[S_next], S_next, u[0])[0]
        # Q(S, A) <- Q(S, A) + alpha [target - Q(S, A)], target = R (S' terminal) or R + gamma value(S')
        target = R if terminated else R + gamma * value_next
        q[A] = q[A] + alpha * (target - q[A])
        if sarsa and ended and S_after == S:  # a new episode starting where the update was: A from the updated Q
            A_after = one.choose(Q[S_after], u_choice, one.available[S_after])
        S, A = S_after, A_after  # S <- S' (and A <- A')
    return Q

def _where_next(S_next: np.ndarray, e: np.ndarray | None, u: np.ndarray, model: _Model, start_column: int | None,
                restart_column: int, in_place: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(S_after, u_choice)``: each run's next state (S', or the next episode's start) and its choice's uniform
    (``in_place``: ``S_after`` is ``S_next``, changed)."""
    if e is None:
        return S_next, u[0]
    S_after = S_next if in_place else S_next.copy()
    S_after[e] = model.starts(None if start_column is None else u[start_column, e])
    u_choice = u[0]
    if restart_column:  # Sarsa after a truncation: the next episode's A has a uniform of its own
        u_choice = u_choice.copy()
        u_choice[e] = u[restart_column, e]
    return S_after, u_choice


def _value(method: str, q: np.ndarray, A_next: np.ndarray | None, epsilon: float, model: _Model,
           S_next: np.ndarray, best: np.ndarray | None = None) -> np.ndarray:
    """The value of S' in each method's target, from the rows ``q = Q(S', .)``: Q(S', A'), the max, or the mean
    (``best``: the rows' maxima, when the caller has them)."""
    if method == "sarsa":
        return q.reshape(-1).take(np.arange(0, q.size, q.shape[1]) + A_next)
    if method == "q_learning":
        return _row_max(q) if best is None else best
    return _expected_value(q, epsilon, model, S_next, best)


# ---------------------------------------------------------------------------- the prediction engine
def _prediction(algorithm: str, method: str, mdp, pi, n_runs, alpha, gamma, n_episodes, seed, V_init,
                max_episode_steps, first_run, record_every) -> TDPredictionRuns:
    """TD(0) and constant-alpha MC, all runs stepped together (see the public functions for their steps)."""
    model, n_runs, alpha, gamma, n_episodes, limit = _checked(algorithm, mdp, n_runs, alpha, gamma, n_episodes,
                                                              max_episode_steps, first_run)
    pi = validate_policy(pi, model.n_states, model.n_actions, model.mask)
    if record_every is not None:
        record_every = check_positive_int(record_every, "record_every")
    n_S = model.n_states
    V = np.array(_initial_table(V_init, (n_S,), n_runs, "V"), order="C")  # (updated through reshape(-1) views)
    deterministic = bool(np.all(pi.max(axis=1) == 1.0))
    choose = _policy_sampler(pi)
    outcome_column, start_column, width = model.columns(int(not deterministic))
    uniforms = _Uniforms(seed, first_run, n_runs, width)

    returns = np.zeros((n_runs, n_episodes))
    lengths = np.zeros((n_runs, n_episodes), dtype=np.int64)
    history = None if record_every is None else np.empty((n_runs, n_episodes // record_every + 1, n_S))
    if history is not None:
        history[:, 0] = V
    V_out = np.empty((n_runs, n_S))
    runs = _Runs(algorithm, n_runs, n_episodes, limit, returns, lengths)
    trajectory: list[tuple[np.ndarray, np.ndarray]] = []  # (S_t, R_{t+1}) of every row, for Monte Carlo
    first = uniforms.next()
    S = np.empty(n_runs, dtype=np.intp)
    S[:] = model.starts(None if start_column is None else first[start_column])
    offset = np.arange(n_runs) * n_S
    flat = V.reshape(-1)
    while runs.rows.size:
        u = uniforms.next()
        # A <- action given by pi for S; take action A, observe R, S'
        A = choose(S, None if deterministic else u[0])
        S_next, R, terminated = model.step(S * model.n_actions + A,
                                           None if outcome_column is None else u[outcome_column])
        if method == "td0":
            # V(S) <- V(S) + alpha [R + gamma V(S') - V(S)]   (R alone when the step terminates)
            cell = offset + S
            target = np.where(terminated, R, R + gamma * flat[offset + S_next])
            flat[cell] += alpha * (target - flat[cell])
        else:
            trajectory.append((S, R))
        # S <- S'
        S = S_next
        e = runs.step(R, terminated)
        if e is None:
            continue
        if method == "mc":  # each ended episode, walked backwards from G = 0 (or V(S_T) when truncated)
            _monte_carlo_updates(flat, offset, trajectory, runs.t_ended, e, alpha, gamma,
                                 np.where(terminated[e], 0.0, flat[offset[e] + S[e]]))
        if history is not None:
            seen = e[(runs.k[e] <= n_episodes) & (runs.k[e] % record_every == 0)]
            history[runs.rows[seen], runs.k[seen] // record_every] = V[seen]
        S[e] = model.starts(None if start_column is None else u[start_column, e])
        finished = runs.finished(e)
        V_out[runs.rows[finished]] = V[finished]
        keep = runs.compact()
        if keep is not None:
            V = V[keep]
            flat = V.reshape(-1)
            alpha, S = alpha[keep], S[keep]
            trajectory = [(s[keep], r[keep]) for s, r in trajectory]
            offset = np.arange(keep.size) * n_S
            uniforms.keep(keep)
        if method == "mc":  # keep the steps of the episodes still going
            longest = int(runs.t.max(initial=0))
            trajectory = trajectory[-longest:] if longest else []
    return TDPredictionRuns(V=V_out, episode_returns=returns, episode_lengths=lengths, history=history)


def _policy_sampler(pi: np.ndarray) -> Callable[[np.ndarray, np.ndarray | None], np.ndarray]:
    """``choose(S, u)``: an action of ``pi(.|S)`` per row, drawn as :func:`sutton.envs.prediction_setup` draws it."""
    cumulative = np.cumsum(pi, axis=1)
    last = np.array([np.flatnonzero(row > 0)[-1] for row in pi])
    greedy = pi.argmax(axis=1)

    def choose(S: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        if u is None:
            return greedy[S]
        return np.minimum((cumulative[S] <= u[:, None]).sum(axis=1), last[S])

    return choose


def _monte_carlo_updates(flat: np.ndarray, offset: np.ndarray, trajectory: list, t: np.ndarray, e: np.ndarray,
                         alpha: np.ndarray, gamma: float, G: np.ndarray) -> None:
    """Eq. 6.1 for the rows ``e`` whose episode just ended, walking back from ``G`` (0, or V(S_T) when truncated).

    ``trajectory[-j]`` holds every row's ``(S, R)`` of ``j`` steps ago; the episode of row
    ``e[i]`` is its last ``t[i]`` entries. Each row walks its own episode backwards; the rows go together.
    """
    T = t
    for j in range(1, int(T.max()) + 1):  # t = T - j: from the last step back to the first
        inside = np.flatnonzero(j <= T)
        rows = e[inside]
        S, R = trajectory[-j]
        # G <- gamma G + R_{t+1};  V(S_t) <- V(S_t) + alpha [G - V(S_t)]
        G[inside] = gamma * G[inside] + R[rows]
        cell = offset[rows] + S[rows]
        flat[cell] += alpha[rows] * (G[inside] - flat[cell])
