"""The run-batched TD engine (sutton.td_batch) against the per-run boxes of sutton.td and sutton.mc.

Three kinds of evidence that the batch runs the boxes:

* **Bits.** On a deterministic model with epsilon = 0 and distinct initial values (so no ties),
  nothing is random, and every run's Q (or V), returns and lengths must equal the box's bit for
  bit: the same updates in the same order of floating-point operations.
* **Statistics.** With exploration the random streams differ from the box's, so we compare
  distributions: the mean over runs of a per-run statistic, batch against box, must agree within
  4 standard errors of the difference (each SE the sample SD over runs / sqrt(runs); a false alarm
  has probability about 6e-5 per comparison). Fixed seeds, so a pass is reproducible.
* **Independence.** A run's numbers depend on the seed and its run number only: the same run
  alone, in a batch of 8, or in a batch of 3 rows (each run taking the row of one that finished)
  gives the same bits. The streams are SplitMix64's, checked against its published outputs.
"""

from __future__ import annotations

import numpy as np
import pytest

from sutton import envs, td, td_batch
from sutton.dp import q_from_v, value_iteration
from sutton.mc import constant_alpha_mc_prediction
from sutton.mdp import TabularMDP
from sutton.models import cliff_walking, frozen_lake, gamblers_problem, gridworld, random_mdp, random_walk
from sutton.models.random_walk import random_walk_values
from tests.helpers import assert_close, assert_equal

CONTROL = {"sarsa": td_batch.sarsa_runs, "q_learning": td_batch.q_learning_runs,
           "expected_sarsa": td_batch.expected_sarsa_runs, "double_q_learning": td_batch.double_q_learning_runs}
PREDICTION = {"td0": td_batch.td0_prediction_runs, "mc": td_batch.constant_alpha_mc_prediction_runs}
#: Standard errors of a difference two means may be apart (module docstring).
Z = 4.0


def ragged_chain() -> TabularMDP:
    """A deterministic chain 0 - 1 - 2 - 3 (terminal 4 to the right) whose states have 1, 2, 3 and 2 actions.

    Action 0 moves right, 1 moves left, 2 (state 2 only) stays; every step costs -1, except
    staying, which costs -0.5. Episodes start in state 0.
    """
    def move(s, a):
        s_next = {0: s + 1, 1: max(s - 1, 0), 2: s}[a]
        return [(1.0, s_next, -0.5 if a == 2 else -1.0, s_next == 4)]

    actions = {0: 1, 1: 2, 2: 3, 3: 2}
    transitions = [[move(s, a) for a in range(actions[s])] for s in range(4)] + [[[(1.0, 4, 0.0, True)]]]
    return TabularMDP(transitions, initial=[1.0, 0, 0, 0, 0], name="ragged chain")


def distinct_Q(mdp: TabularMDP, seed: int = 1) -> np.ndarray:
    """Initial values with no two equal in a row (so epsilon = 0 never meets a tie)."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(mdp.n_states, mdp.n_actions))


def z_score(a: np.ndarray, b: np.ndarray) -> float:
    """|mean(a) - mean(b)| in standard errors of the difference of the two means."""
    se = np.hypot(a.std(ddof=1) / np.sqrt(a.size), b.std(ddof=1) / np.sqrt(b.size))
    return float(abs(a.mean() - b.mean()) / se)


# ---------------------------------------------------------------------------- bits: the box's own numbers
@pytest.mark.parametrize("method", ["sarsa", "q_learning", "expected_sarsa"])
def test_every_run_equals_the_box_on_a_deterministic_model_with_epsilon_0(method):
    """With epsilon 0, no ties and deterministic moves nothing is random: each row must be the box's run, bit for bit.

    The three rows have different step sizes (alpha per run), and cliff walking's cliff sends
    runs back to the start, so the runs' episodes end at different steps.
    """
    mdp = cliff_walking()
    Q_init = distinct_Q(mdp)
    alphas = [0.1, 0.5, 0.9]
    runs = CONTROL[method](mdp, 3, alpha=np.array(alphas), epsilon=0.0, n_episodes=20, seed=0, Q_init=Q_init)
    for i, alpha in enumerate(alphas):
        box = getattr(td, method)(mdp.to_env(), alpha=alpha, epsilon=0.0, n_episodes=20, seed=9, Q_init=Q_init)
        for field in ("Q", "episode_returns", "episode_lengths"):
            assert_equal(getattr(runs, field)[i], getattr(box, field),
                         f"{method}_runs, run {i} (alpha {alpha}): {field} differs from sutton.td.{method}'s")
        assert_equal(runs.run(i).policy, box.policy, f"{method}_runs: run({i}).policy is not the box's")


@pytest.mark.parametrize("method", ["sarsa", "q_learning", "expected_sarsa"])
def test_ragged_actions_and_time_limits_give_the_box_s_bits(method):
    """States with 1, 2 and 3 actions, and a time limit of 3 steps (a truncation bootstraps): the box's bits.

    Expected Sarsa's mean runs over the state's own actions; the missing entries of Q are -inf.
    """
    mdp = ragged_chain()
    Q_init = distinct_Q(mdp, seed=3)
    runs = CONTROL[method](mdp, 2, alpha=np.array([0.3, 0.8]), epsilon=0.0, n_episodes=15, seed=0, Q_init=Q_init,
                           max_episode_steps=3)
    for i, alpha in enumerate((0.3, 0.8)):
        box = getattr(td, method)(mdp.to_env(), alpha=alpha, epsilon=0.0, n_episodes=15, seed=0, Q_init=Q_init,
                                  max_episode_steps=3)
        assert_equal(runs.Q[i], box.Q, f"{method}_runs on a model with ragged actions and a time limit: Q of run {i}")
        assert_equal(runs.episode_lengths[i], box.episode_lengths, f"{method}_runs: episode lengths of run {i}")
    assert np.all(np.isinf(runs.Q[:, 0, 1:])), "the entries of actions a state lacks must stay -inf"


@pytest.mark.parametrize("start, limit", [(6, None), (3, 6)])
@pytest.mark.parametrize("method", ["td0", "mc"])
def test_prediction_equals_the_box_with_a_deterministic_policy(method, start, limit):
    """TD(0) and constant-alpha MC of a deterministic policy on the deterministic grid world: the box's bits.

    The policy goes left, and up in the first column, so from cell 6 every episode walks to the
    corner 0 (4 steps); from cell 3 it goes up into the top wall for ever, and a time limit of 6
    steps truncates each episode (TD bootstraps from V(S'); MC starts its walk from V(S_T)).
    """
    mdp = gridworld()
    up, left = 0, 3
    pi = np.full(mdp.n_states, left)
    pi[[3, 4, 8, 12]] = up
    model = TabularMDP(mdp.transitions, initial=np.eye(mdp.n_states)[start], name="grid")
    V_init = np.random.default_rng(2).uniform(-1, 1, mdp.n_states)
    box_function = td.td0_prediction if method == "td0" else constant_alpha_mc_prediction
    runs = PREDICTION[method](model, pi, 2, alpha=np.array([0.2, 0.6]), n_episodes=5, seed=0, V_init=V_init,
                              max_episode_steps=limit)
    for i, alpha in enumerate((0.2, 0.6)):
        box = box_function(model.to_env(), pi, alpha=alpha, n_episodes=5, seed=0, V_init=V_init,
                           max_episode_steps=limit)
        assert_equal(runs.V[i], box.V, f"{method} from cell {start} (time limit {limit}): V of run {i}")
        assert_equal(runs.episode_returns[i], box.episode_returns, f"{method}: returns of run {i}")
        assert_equal(runs.episode_lengths[i], box.episode_lengths, f"{method}: lengths of run {i}")


# ---------------------------------------------------------------------------- independence of the batch
@pytest.mark.parametrize("method", list(CONTROL))
@pytest.mark.parametrize("model", ["frozen_lake", "random_mdp"])
def test_a_run_has_the_same_bits_alone_in_a_batch_and_in_chunks(method, model, monkeypatch):
    """Run i draws from its own stretch of one stream: alone, among 8, in a batch of 3 rows: the same bits.

    FrozenLake's moves are random (the outcome's uniform); the random MDP's starts are too. With
    3 rows for 8 runs, runs 3..7 start in the rows of runs that finished, at other steps of the batch.
    """
    mdp = frozen_lake() if model == "frozen_lake" else random_mdp(6, 3, seed=4)
    kwargs = dict(alpha=0.5, epsilon=0.2, n_episodes=30, seed=11, max_episode_steps=50)
    batch = CONTROL[method](mdp, 8, **kwargs)
    for i in (0, 5):
        alone = CONTROL[method](mdp, 1, first_run=i, **kwargs)
        assert_equal(alone.Q[0], batch.Q[i], f"{method}_runs: run {i} alone differs from run {i} among 8")
        assert_equal(alone.episode_returns[0], batch.episode_returns[i], f"{method}_runs: returns of run {i}")
    monkeypatch.setattr(td_batch, "_BATCH_ROWS", 3)
    chunked = CONTROL[method](mdp, 8, **kwargs)
    assert_equal(chunked.Q, batch.Q, f"{method}_runs: 8 runs in 3 rows differ from 8 runs in 8 rows")
    assert_equal(chunked.episode_lengths, batch.episode_lengths, f"{method}_runs: lengths in 3 rows")
    again = CONTROL[method](mdp, 8, **kwargs)
    assert_equal(again.episode_lengths, batch.episode_lengths, "same seed, same bits")
    other = CONTROL[method](mdp, 8, **{**kwargs, "seed": 12})
    assert not np.array_equal(other.episode_lengths, batch.episode_lengths), "another seed gives other runs"


@pytest.mark.parametrize("method", list(CONTROL))
@pytest.mark.parametrize("model", ["cliff_walking", "frozen_lake"])
def test_runs_refilling_rows_give_the_bits_of_one_batch(method, model, monkeypatch):
    """300 runs in 128 rows (172 of them start in the rows of finished ones) equal 300 runs in 300 rows, bit for bit.

    No run is finished alone in plain Python (``_TAIL_ROWS = 0``), so the rows that wait for the
    next runs (two at a time with 128 rows: they go on stepping, unrecorded, meanwhile), the new
    runs' tables, step sizes, counts, returns and uniforms, and the batch shrinking at the end are
    all tested. Cliff walking pays -1 a step (a return carried over from a finished run would
    show) and its runs finish at different steps; FrozenLake's moves are random, and its episodes
    are cut at 20 steps.
    """
    mdp, limit = (cliff_walking(), None) if model == "cliff_walking" else (frozen_lake(), 20)
    monkeypatch.setattr(td_batch, "_TAIL_ROWS", 0)
    kwargs = dict(alpha=np.linspace(0.1, 1.0, 300), epsilon=0.2, n_episodes=15, seed=21, max_episode_steps=limit)
    whole = CONTROL[method](mdp, 300, **kwargs)
    monkeypatch.setattr(td_batch, "_BATCH_ROWS", 128)
    refilled = CONTROL[method](mdp, 300, **kwargs)
    for name in ("Q", "episode_returns", "episode_lengths"):
        assert_equal(getattr(refilled, name), getattr(whole, name), f"{method}_runs: {name} of 300 runs in 128 rows")


def test_the_streams_are_splitmix64():
    """Run 0 of a key reads SplitMix64 from that state: its published first outputs for states 0 and 1234567.

    The outputs as 64-bit integers are those printed by the algorithm's reference C code (state 0:
    0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f; state 1234567: 6457827717110365317,
    3203168211198807973, 9817491932198370423); a double is the top 53 bits times 2**-53.
    """
    published = {0: [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F],
                 1234567: [6457827717110365317, 3203168211198807973, 9817491932198370423]}
    origins = np.array(list(published), dtype=np.uint64)
    drawn = td_batch._splitmix64(origins, 0, 3)
    assert_equal(drawn, np.array([[z >> 11 for z in zs] for zs in published.values()]).T * 2.0**-53,
                 "SplitMix64's first three outputs from states 0 and 1234567")
    assert_equal(td_batch._splitmix64(origins, 2, 1), drawn[2:], "number 2 drawn on its own")


def test_each_run_reads_its_own_stretch_of_the_stream():
    """Run i's number n is SplitMix64's number i * 2**40 + n: the engine's streams against a plain-integer reading.

    Also a block drawn for several runs at once, continued row by row (the tail), and restarted
    for another run: each equals the plain reading of that run's stretch.
    """
    mask = 2**64 - 1

    def number(key: int, run: int, n: int) -> float:  # SplitMix64, written with Python integers
        z = (key + (run * 2**40 + n + 1) * 0x9E3779B97F4A7C15) & mask
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return ((z ^ (z >> 31)) >> 11) * 2.0**-53

    uniforms = td_batch._Uniforms(seed=7, first_run=5, n_runs=3, width=2)
    key = int(uniforms.key)
    steps = [uniforms.next().copy() for _ in range(uniforms.steps + 3)]  # (into the second block)
    for row in range(3):
        stream = np.concatenate([step[:, row] for step in steps])
        assert_equal(stream, [number(key, 5 + row, n) for n in range(stream.size)], f"run {5 + row}'s stream")
    first = uniforms.restart(np.array([1]), np.array([40]))  # row 1 starts run 40
    taken = [uniforms.next()[:, 1] for _ in range(uniforms.steps)]
    assert_equal(np.concatenate([first[:, 0], *taken]), [number(key, 40, n) for n in range(2 * (uniforms.steps + 1))],
                 "a run started in a row mid-block reads its stream from its number 0")
    rest, taken = next(uniforms.stream(1)), 2 * (uniforms.steps + 1)
    assert_equal(rest, [number(key, 40, n) for n in range(taken, taken + len(rest))],
                 "the row's numbers not taken yet, for the plain-Python tail")


def test_the_uniforms_are_uniform_and_the_runs_uncorrelated():
    """200,000 numbers of each of 4 runs: mean 1/2, variance 1/12, and each pair of runs' correlation 0.

    Each within 4.5 standard errors: the mean's SE is sqrt(1/12 / n), the variance's sqrt(1/180 / n)
    (the variance of (U - 1/2)**2 is 1/80 - 1/144 = 1/180), a correlation's 1 / sqrt(n).
    """
    n = 200_000
    u = td_batch._splitmix64(td_batch._Uniforms(seed=3, first_run=0, n_runs=4, width=1).origin, 0, n)
    assert np.all(np.abs(u.mean(axis=0) - 0.5) < 4.5 * np.sqrt(1 / 12 / n)), u.mean(axis=0)
    assert np.all(np.abs(u.var(axis=0) - 1 / 12) < 4.5 * np.sqrt(1 / 180 / n)), u.var(axis=0)
    correlation = np.corrcoef(u.T)[np.triu_indices(4, 1)]
    assert np.all(np.abs(correlation) < 4.5 / np.sqrt(n)), correlation


@pytest.mark.parametrize("method", list(PREDICTION))
def test_prediction_runs_are_independent_of_the_batch(method):
    """The random walk's moves are random: run 3 alone and among 6 must give the same V and history."""
    mdp = random_walk()
    kwargs = dict(alpha=0.1, n_episodes=20, seed=5, V_init=0.5, record_every=5)
    batch = PREDICTION[method](mdp, mdp.uniform_policy(), 6, **kwargs)
    alone = PREDICTION[method](mdp, mdp.uniform_policy(), 1, first_run=3, **kwargs)
    assert_equal(alone.V[0], batch.V[3], f"{method}: run 3 alone differs from run 3 among 6")
    assert_equal(alone.history[0], batch.history[3], f"{method}: the history of run 3")
    assert_equal(batch.history[:, 0], np.full((6, 7), 0.5), "history[:, 0] is V_init")
    assert_equal(batch.history[:, -1], batch.V, "the last entry of the history is the final V")


# ---------------------------------------------------------------------------- statistics: the box's distribution
@pytest.mark.parametrize("method", list(CONTROL))
def test_cliff_walking_statistics_match_the_box(method):
    """Mean return over 30 episodes and the first episode's length: batch (2,000 runs) vs box (50 runs), within 4 SE.

    The first episode starts from Q = 0, where every choice is a tie: its length tests the tie
    rule (random among the tied greedy actions) as much as the exploration.
    """
    mdp = cliff_walking()
    runs = CONTROL[method](mdp, 2000, alpha=0.5, epsilon=0.1, n_episodes=30, seed=1)
    env = mdp.to_env()
    boxes = [getattr(td, method)(env, alpha=0.5, epsilon=0.1, n_episodes=30, seed=s) for s in range(50)]
    box_mean = np.array([b.episode_returns.mean() for b in boxes])
    box_first = np.array([b.episode_lengths[0] for b in boxes], dtype=float)
    z = z_score(runs.episode_returns.mean(axis=1), box_mean)
    assert z <= Z, f"{method}_runs: mean return over 30 episodes is {z:.1f} SE from the box's"
    z = z_score(runs.episode_lengths[:, 0].astype(float), box_first)
    assert z <= Z, f"{method}_runs: the first episode's length is {z:.1f} SE from the box's (the tie rule?)"


@pytest.mark.parametrize("method", list(PREDICTION))
def test_random_walk_errors_match_the_box(method):
    """RMS error of V after 25 episodes of the random walk (Example 6.2's measure), batch vs box, within 4 SE."""
    mdp = random_walk()
    truth = random_walk_values()[1:-1]
    alpha = 0.1 if method == "td0" else 0.03
    runs = PREDICTION[method](mdp, mdp.uniform_policy(), 1000, alpha=alpha, n_episodes=25, seed=2, V_init=0.5)
    box_function = td.td0_prediction if method == "td0" else constant_alpha_mc_prediction
    box = [box_function(mdp.to_env(), mdp.uniform_policy(), alpha=alpha, n_episodes=25, seed=s, V_init=0.5).V
           for s in range(100)]
    rms_runs = np.sqrt(((runs.V[:, 1:-1] - truth) ** 2).mean(axis=1))
    rms_box = np.sqrt(((np.array(box)[:, 1:-1] - truth) ** 2).mean(axis=1))
    z = z_score(rms_runs, rms_box)
    assert z <= Z, f"{method}: RMS error after 25 episodes is {z:.1f} SE from the box's"


def test_double_q_learning_converges_to_q_star_on_a_deterministic_model():
    """On a deterministic model both tables of Double Q-learning converge to q* (value iteration), and so their mean."""
    mdp = ragged_chain()
    q_star = q_from_v(mdp, value_iteration(mdp, gamma=1.0, theta=1e-12).V, 1.0)
    runs = td_batch.double_q_learning_runs(mdp, 4, alpha=0.5, epsilon=0.5, n_episodes=3000, seed=0)
    for i in range(4):
        assert_close(runs.Q[i][mdp.action_mask], q_star[mdp.action_mask], atol=1e-6,
                     err_msg=f"double_q_learning_runs: run {i}'s (Q1 + Q2) / 2 is not q*")


# ---------------------------------------------------------------------------- the choice, masks, errors
def test_epsilon_greedy_choice_has_the_package_s_distribution():
    """One uniform per choice: epsilon/|A(s)| to each available action, (1 - epsilon)/k more to each of k tied ones.

    100,000 choices; each frequency within 4 binomial standard errors of its probability.
    """
    n = 100_000
    u = np.random.default_rng(0).random(n)
    q = np.tile([1.0, 1.0, 0.0, -np.inf], (n, 1))  # actions 0, 1 tie; 3 is missing
    A = td_batch._epsilon_greedy(q, u, 0.3, np.full(n, 3))
    expected = np.array([0.1 + 0.35, 0.1 + 0.35, 0.1, 0.0])
    freq = np.bincount(A, minlength=4) / n
    se = np.sqrt(expected * (1 - expected) / n)
    assert np.all(np.abs(freq - expected) <= Z * se + 1e-12), f"choice frequencies {freq}, expected {expected}"


def test_missing_actions_are_never_taken():
    """The gambler's problem has ragged stakes: Q stays -inf where a state lacks the action, in every run."""
    mdp = gamblers_problem(goal=8)
    runs = td_batch.q_learning_runs(mdp, 20, alpha=0.5, epsilon=0.5, n_episodes=50, seed=0)
    assert np.all(np.isinf(runs.Q[:, ~mdp.action_mask])), "an action a state lacks got a value"
    assert np.all(np.isfinite(runs.Q[:, mdp.action_mask])), "an available action lost its value"


def test_results_save_and_load_exactly(tmp_path):
    """The results round-trip through .npz without pickle (sutton.results.NpzResult)."""
    runs = td_batch.sarsa_runs(cliff_walking(), 3, n_episodes=5, seed=0)
    loaded = td_batch.TDControlRuns.load(runs.save(tmp_path / "runs"))
    for field in ("Q", "episode_returns", "episode_lengths", "action_mask"):
        assert_equal(getattr(loaded, field), getattr(runs, field), f"{field} after save/load")
    mdp = random_walk()
    prediction = td_batch.td0_prediction_runs(mdp, mdp.uniform_policy(), 2, n_episodes=4, seed=0)
    assert td_batch.TDPredictionRuns.load(prediction.save(tmp_path / "v")).history is None


@pytest.mark.parametrize("kwargs, match", [
    (dict(alpha=0.0), "alpha"), (dict(alpha=1.5), "alpha"), (dict(alpha=np.array([0.1, 0.2])), "one step size"),
    (dict(epsilon=1.5), "epsilon"), (dict(gamma=-0.1), "gamma"), (dict(n_episodes=0), "n_episodes"),
    (dict(Q_init=np.zeros((2, 2))), "shape"), (dict(first_run=-1), "first_run"), (dict(max_episode_steps=0), "max"),
])
def test_bad_arguments_are_refused(kwargs, match):
    """Every argument is checked at the boundary, with a message that names it."""
    with pytest.raises(ValueError, match=match):
        td_batch.sarsa_runs(cliff_walking(), 3, **kwargs)


def test_errors_for_an_env_a_bad_policy_and_an_endless_episode(monkeypatch):
    """An env instead of a model, a policy on a missing action, and an episode that never ends are refused."""
    with pytest.raises(TypeError, match="TabularMDP"):
        td_batch.q_learning_runs(cliff_walking().to_env(), 2)
    with pytest.raises(ValueError, match="n_runs"):
        td_batch.q_learning_runs(cliff_walking(), 0)
    mdp = random_walk()
    with pytest.raises(ValueError, match="pi"):
        td_batch.td0_prediction_runs(mdp, np.full((mdp.n_states, 2), 0.5), 2)
    loop = TabularMDP([[[(1.0, 0, -1.0, False)]]], name="loop")
    monkeypatch.setattr(envs, "MAX_EPISODE_STEPS", 50)
    with pytest.raises(envs.EndlessEpisodeError, match="max_episode_steps"):
        td_batch.sarsa_runs(loop, 2, n_episodes=1)
    with pytest.raises(envs.EndlessEpisodeError):
        td_batch.td0_prediction_runs(loop, loop.uniform_policy(), 2, n_episodes=1)
    truncated = td_batch.sarsa_runs(loop, 2, n_episodes=3, max_episode_steps=7)
    assert_equal(truncated.episode_lengths, np.full((2, 3), 7), "a time limit cuts every endless episode")


@pytest.mark.parametrize("method", ["sarsa", "q_learning", "expected_sarsa"])
@pytest.mark.parametrize("model", ["cliff_walking", "frozen_lake", "random_mdp", "ragged_chain"])
def test_the_last_runs_finished_one_by_one_give_the_batch_s_bits(method, model, monkeypatch):
    """The last few runs of a batch are finished one at a time in plain Python (``_TAIL_ROWS``): the same bits.

    Three ways through the same runs: the batch to the end (``_TAIL_ROWS = 0``), the default, and
    every run alone from its first episode's end (``_TAIL_ROWS`` above the batch). Cliff walking with
    three step sizes (the runs end at different times), FrozenLake's random moves and time limit, the
    random MDP's random starts, the ragged chain's missing actions and truncations (Sarsa's restart uniform).
    """
    mdp = {"cliff_walking": cliff_walking, "frozen_lake": frozen_lake, "ragged_chain": ragged_chain,
           "random_mdp": lambda: random_mdp(6, 3, seed=4)}[model]()
    kwargs = dict(alpha=np.repeat([0.2, 0.6, 1.0], 10), epsilon=0.2, n_episodes=60, seed=8,
                  max_episode_steps=None if model == "cliff_walking" else 12)
    found = {}
    for tail in (0, td_batch._TAIL_ROWS, 10**6):
        monkeypatch.setattr(td_batch, "_TAIL_ROWS", tail)
        found[tail] = CONTROL[method](mdp, 30, **kwargs)
    batch = found[0]
    for tail, result in found.items():
        for field in ("Q", "episode_returns", "episode_lengths"):
            assert_equal(getattr(result, field), getattr(batch, field),
                         f"{method}_runs on {model}: {field} with the last {tail} runs finished one by one differs "
                         "from the batch's (the plain-Python path must make the same operations in the same order)")


@pytest.mark.parametrize("tail", [0, 10**6])
def test_the_endless_limit_is_reached_at_its_step_exactly(tail, monkeypatch):
    """``t.max()`` is read only when an episode could have reached the limit: the error still comes at its step.

    A corridor of 30 cells has episodes of exactly 30 steps: a limit of 31 lets them end (in the
    batch, and in the runs finished one by one after the first episode), a limit of 30 stops the
    first episode at its step 30.
    """
    corridor = TabularMDP([[[(1.0, s + 1, -1.0, s == 29)]] for s in range(30)] + [[[(1.0, 30, 0.0, True)]]],
                          initial=np.eye(31)[0], name="corridor")
    monkeypatch.setattr(td_batch, "_TAIL_ROWS", tail)
    monkeypatch.setattr(envs, "MAX_EPISODE_STEPS", 31)
    result = td_batch.q_learning_runs(corridor, 3, n_episodes=4, seed=0)
    assert_equal(result.episode_lengths, np.full((3, 4), 30), "every episode of the corridor is 30 steps")
    monkeypatch.setattr(envs, "MAX_EPISODE_STEPS", 30)
    with pytest.raises(envs.EndlessEpisodeError, match="ran 30 steps"):
        td_batch.q_learning_runs(corridor, 3, n_episodes=4, seed=0)
