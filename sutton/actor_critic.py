"""Chapter 13, §13.5: actor-critic methods, one step at a time and with eligibility traces.

REINFORCE with baseline (:func:`sutton.pg.reinforce_with_baseline`) waits for the end of an
episode and compares the return ``G_t`` with a learned ``v(S_t, w)``. An actor-critic replaces
the return by the one-step return ``R + gamma v(S', w)`` (eq. 13.12): the state value is now a
*critic* that bootstraps, the TD error ``delta = R + gamma v(S', w) - v(S, w)`` says whether the
action just taken turned out better or worse than expected, and both the policy (the *actor*)
and the value learn after every step, online, without waiting for the episode to end. The
bootstrapping adds bias and removes most of the variance.

* :func:`one_step_actor_critic`, the first box of §13.5;
* :func:`actor_critic_traces`, the second box: accumulating eligibility traces ``z_theta`` and
  ``z_w`` (§12.7's TD(lambda) for the critic, the same idea for the actor), so that one TD error
  updates every recent step; with both lambdas 0 it is the one-step box, bit for bit;
* :class:`ActorCriticRun`, the plumbing the two share (argument checks, the generator, env steps
  with the time limit, the records), kept out of the boxes' lines.

Policies are those of :mod:`sutton.approximation` (``SoftmaxLinearPolicy`` and
``SoftmaxMLPPolicy`` for Discrete actions, ``GaussianLinearPolicy`` for a Box of continuous
actions, §13.7), and values ``LinearValue`` or ``MLPValue``; all are trained in place through
their flat parameter vectors ``policy.theta`` and ``value.w``.

Episode ends follow gymnasium: a *terminated* step enters a terminal state, whose value is 0, so
``delta = R - v(S, w)``; a *truncated* step (a time limit) ends the episode without entering a
terminal state, so ``delta`` still bootstraps from ``v(S', w)``. An env without a time limit whose
episode runs :data:`sutton.envs.MAX_EPISODE_STEPS` steps raises :class:`sutton.envs.EndlessEpisodeError`.

Example:
    >>> from sutton.approximation import LinearValue, SoftmaxLinearPolicy
    >>> from sutton.features import short_corridor_features, tabular_state_features
    >>> from sutton.models import short_corridor
    >>> policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[-1.47, 1.47])   # pi(right) = 0.05
    >>> v = LinearValue(tabular_state_features(4))          # the critic tells the cells apart
    >>> result = one_step_actor_critic(short_corridor().to_env(), policy, v, 2**-6, 2**-4, 1.0, 500, seed=0)
    >>> bool(0.4 < policy.probs(0)[1] < 0.8)                  # near the best, 2 - sqrt(2) = 0.586
    True
"""

from __future__ import annotations

import struct
from math import exp, isfinite
from typing import Any, Iterator

import gymnasium as gym
import numpy as np

import sutton.envs
from sutton.approximation import LinearValue, SoftmaxLinearPolicy, _pick, _shifted_exponentials
from sutton.checks import check_finite, check_gamma, check_in_range, check_step_size
from sutton.envs import EndlessEpisodeError, peel
from sutton.features import _polynomial_layout
from sutton.pg import PolicyGradientResult, _Run

__all__ = ["one_step_actor_critic", "actor_critic_traces", "ActorCriticRun"]

#: The functions a student writes in ``python -m sutton exercise actor_critic``.
EXERCISES = ("one_step_actor_critic", "actor_critic_traces")


# ============================================================================ the boxes of §13.5
def one_step_actor_critic(
    env: gym.Env,
    policy: Any,
    value: Any,
    alpha_theta: float,
    alpha_w: float,
    gamma: float,
    n_episodes: int,
    seed: int | np.random.Generator | None = None,
    record_history: bool = False,
) -> PolicyGradientResult:
    """§13.5, One-step Actor-Critic (episodic), for estimating pi_theta ≈ pi*.

    After every step, the critic's TD error ``delta = R + gamma v(S', w) - v(S, w)`` moves the
    critic ``w`` towards the one-step return and the actor ``theta`` along
    ``I delta grad ln pi(A | S, theta)``, where ``I = gamma^t`` is the discount of step ``t``.

    Pseudocode:
        1. Take a differentiable policy ``pi(a | s, theta)``, a differentiable state value
           ``v(s, w)`` and step sizes ``alpha_theta > 0``, ``alpha_w > 0``; ``theta`` and ``w``
           start wherever the caller set them.
        2. Loop for each episode:
            1. ``S <-`` the episode's first state.
            2. ``I <- 1``.
            3. Loop while ``S`` is not terminal (and the episode has not been cut off):
                1. ``A ~ pi(. | S, theta)``.
                2. Take ``A``; observe ``S'`` and ``R``.
                3. ``delta <- R + gamma v(S', w) - v(S, w)``, where ``v(S', w)`` counts as 0 when
                   ``S'`` is terminal.
                4. ``w <- w + alpha_w delta grad v(S, w)``.
                5. ``theta <- theta + alpha_theta I delta grad ln pi(A | S, theta)``.
                6. ``I <- gamma I``.
                7. ``S <- S'``.

    Step 3.3 is computed once, before either update: the critic's update (3.4) does not change
    the ``delta`` that the actor uses (3.5). Step 3.5 multiplies as ``(alpha_theta delta) (I grad)``,
    the grouping of :func:`actor_critic_traces`, so that with both lambdas 0 the two give the same bits.

    For the package's linear actor and critic on ``per_action_features`` and ``state_features``
    a private fast path runs these steps (the same bits, about 3.5 times faster on CartPole-v1: see the
    Chapter 13 page's Speed section); an exercise solution does not need one.

    Set-up and episode ends (:class:`ActorCriticRun` does the plumbing, in this order):
    ``run = ActorCriticRun("one_step_actor_critic", env, policy, value, n_episodes, seed, record_history)``
    checks the env, policy, value and ``n_episodes`` and makes the one generator ``run.rng``
    (draw every action from it: ``policy.sample(S, run.rng)``); then check the step sizes and
    ``gamma`` (:func:`sutton.checks.check_step_size` with the names ``"alpha_theta"`` and
    ``"alpha_w"``, :func:`sutton.checks.check_gamma`). ``S = run.reset()`` starts each episode
    (the first reset is seeded from ``run.rng``). ``S', R, terminated, truncated = run.step(A)``
    takes one step: it applies the env's time limit (``truncated``), records the episode's return
    and length, and raises :class:`sutton.envs.EndlessEpisodeError` after
    :data:`sutton.envs.MAX_EPISODE_STEPS` steps of an env with no time limit. The episode ends
    when ``terminated or truncated``; a ``terminated`` step's ``v(S', w)`` is 0, a ``truncated``
    step's is the estimate ``value.value(S')`` (a time limit is not a terminal state). After each
    episode call ``check_finite(w, "w", k + 1, "alpha_w", alpha_w)`` and
    ``check_finite(theta, "theta", k + 1, "alpha_theta", alpha_theta)`` (:func:`sutton.checks.check_finite`),
    then ``run.end_episode()``; at the end return ``run.result(w=w.copy())``.
    ``policy.theta`` and ``value.w`` are the live parameters: update them in place (``+=``).

    Args:
        env: a gymnasium env: Discrete actions for a softmax policy, a Box of shape
            ``(action_dim,)`` for :class:`~sutton.approximation.GaussianLinearPolicy`.
        policy: the actor, with ``theta``, ``sample(s, rng)`` and ``grad_log_prob(s, a)``; trained in place.
        value: the critic, with ``w``, ``value(s)`` and ``grad(s)``
            (:class:`~sutton.approximation.LinearValue`, :class:`~sutton.approximation.MLPValue`); trained in place.
        alpha_theta: the actor's step size, > 0.
        alpha_w: the critic's step size, > 0.
        gamma: the discount rate in ``[0, 1]``.
        n_episodes: the number of episodes.
        seed: seeds the action choices and the env's first ``reset``.
        record_history: keep ``theta`` before every episode and after the last (``theta_history``).

    Returns:
        A :class:`~sutton.pg.PolicyGradientResult` with ``policy`` and ``value`` (the objects
        passed in), ``theta`` and ``w`` (copies of their final parameters), ``episode_returns``
        (each episode's undiscounted sum of rewards, shape ``(n_episodes,)``), ``episode_lengths``
        (steps per episode), ``episode_terminated`` (``False`` where a time limit cut the episode)
        and ``theta_history`` (shape ``(n_episodes + 1, n_params)`` with ``record_history``, else ``None``).

    Raises:
        TypeError: an env, policy or value without the interface above.
        ValueError: bad ``alpha_theta``, ``alpha_w``, ``gamma`` or ``n_episodes`` (the message names it).
        FloatingPointError: ``theta`` or ``w`` became infinite or NaN (a step size is too large).
        EndlessEpisodeError: an episode ran :data:`sutton.envs.MAX_EPISODE_STEPS` steps (no time limit).

    Example:
        >>> from sutton.approximation import LinearValue, SoftmaxLinearPolicy
        >>> from sutton.features import short_corridor_features, tabular_state_features
        >>> from sutton.models import short_corridor
        >>> policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[-1.47, 1.47])
        >>> v = LinearValue(tabular_state_features(4))
        >>> result = one_step_actor_critic(short_corridor().to_env(), policy, v, 2**-6, 2**-4, 1.0, 100, seed=1)
        >>> result.episode_returns.shape, bool(policy.probs(0)[1] > 0.05), bool(result.w[0] < 0), float(result.w[3])
        ((100,), True, True, 0.0)
    """
    run = ActorCriticRun("one_step_actor_critic", env, policy, value, n_episodes, seed, record_history)
    alpha_theta, alpha_w = check_step_size(alpha_theta, "alpha_theta"), check_step_size(alpha_w, "alpha_w")
    gamma = check_gamma(gamma)
    theta, w = policy.theta, value.w  # theta and w as the caller set them (live views)
    if _polynomial_fast_path(policy, value):  # the same steps and bits, faster (issue 14's speed target)
        return _one_step_polynomial(run, policy, value, alpha_theta, alpha_w, gamma, n_episodes, seed)
    for k in range(n_episodes):  # Loop for each episode
        S = run.reset()  # S <- the episode's first state
        I = 1.0  # I <- 1
        terminated = truncated = False
        while not (terminated or truncated):  # Loop while S is not terminal (nor cut off)
            A = policy.sample(S, run.rng)  # A ~ pi(.|S, theta)
            S_next, R, terminated, truncated = run.step(A)  # Take A; observe S' and R
            # delta <- R + gamma v(S', w) - v(S, w)   (v(S', w) = 0 if S' is terminal; a cut-off S' bootstraps)
            delta = R + (0.0 if terminated else gamma * value.value(S_next)) - value.value(S)
            # w <- w + alpha_w delta grad v(S, w)
            w += (alpha_w * delta) * value.grad(S)
            # theta <- theta + alpha_theta I delta grad ln pi(A | S, theta)
            theta += (alpha_theta * delta) * (I * policy.grad_log_prob(S, A))
            I *= gamma  # I <- gamma I
            S = S_next  # S <- S'
        check_finite(w, "w", k + 1, "alpha_w", alpha_w)  # a step size too large makes w or theta diverge
        check_finite(theta, "theta", k + 1, "alpha_theta", alpha_theta)
        run.end_episode()
    return run.result(w=w.copy())


def actor_critic_traces(
    env: gym.Env,
    policy: Any,
    value: Any,
    alpha_theta: float,
    alpha_w: float,
    lambda_theta: float,
    lambda_w: float,
    gamma: float,
    n_episodes: int,
    seed: int | np.random.Generator | None = None,
    record_history: bool = False,
) -> PolicyGradientResult:
    """§13.5, Actor-Critic with Eligibility Traces (episodic), for estimating pi_theta ≈ pi*.

    As :func:`one_step_actor_critic`, but each TD error updates along *eligibility traces*:
    ``z_w`` accumulates the critic's gradients and ``z_theta`` the actor's (discounted by
    ``I``), each fading by ``gamma lambda`` per step, so that one surprise credits every recent
    step, not only the last. ``lambda = 0`` keeps only the last step (the one-step box);
    ``lambda = 1`` approaches a Monte-Carlo return.

    Pseudocode:
        1. Take a differentiable policy ``pi(a | s, theta)``, a differentiable state value
           ``v(s, w)``, trace-decay rates ``lambda_theta, lambda_w`` in ``[0, 1]`` and step
           sizes ``alpha_theta > 0``, ``alpha_w > 0``; ``theta`` and ``w`` start wherever the
           caller set them.
        2. Loop for each episode:
            1. ``S <-`` the episode's first state.
            2. ``z_theta <- 0`` and ``z_w <- 0`` (vectors the sizes of ``theta`` and ``w``).
            3. ``I <- 1``.
            4. Loop while ``S`` is not terminal (and the episode has not been cut off):
                1. ``A ~ pi(. | S, theta)``.
                2. Take ``A``; observe ``S'`` and ``R``.
                3. ``delta <- R + gamma v(S', w) - v(S, w)``, where ``v(S', w)`` counts as 0 when
                   ``S'`` is terminal.
                4. ``z_w <- gamma lambda_w z_w + grad v(S, w)``.
                5. ``z_theta <- gamma lambda_theta z_theta + I grad ln pi(A | S, theta)``.
                6. ``w <- w + alpha_w delta z_w``.
                7. ``theta <- theta + alpha_theta delta z_theta``.
                8. ``I <- gamma I``.
                9. ``S <- S'``.

    The traces are *accumulating* and start at 0 in every episode (none carries over from the
    last one). Steps 4.4-4.5 are done in place (``z *= gamma lambda; z += ...``, the same
    numbers). With ``lambda_theta = lambda_w = 0`` every step gives exactly the numbers of
    :func:`one_step_actor_critic` (the tests check the bits).

    Set-up and episode ends: exactly as in :func:`one_step_actor_critic`, with the name
    ``"actor_critic_traces"`` (``run = ActorCriticRun("actor_critic_traces", env, policy, value,
    n_episodes, seed, record_history)``, then the checks of the step sizes, ``gamma``, and of
    ``lambda_theta`` and ``lambda_w`` in ``[0, 1]`` by
    ``sutton.checks.check_in_range(lambda_theta, "lambda_theta", 0.0, 1.0)``; ``run.reset()``,
    ``run.step(A)``, ``check_finite`` of ``w`` then ``theta`` after each episode, ``run.end_episode()``,
    ``run.result(w=w.copy())``). Terminated steps do not bootstrap; truncated ones do.

    Args:
        env: a gymnasium env (Discrete actions for a softmax policy, a Box for a Gaussian one).
        policy: the actor, trained in place.
        value: the critic, trained in place.
        alpha_theta: the actor's step size, > 0.
        alpha_w: the critic's step size, > 0.
        lambda_theta: the actor's trace-decay rate in ``[0, 1]``.
        lambda_w: the critic's trace-decay rate in ``[0, 1]``.
        gamma: the discount rate in ``[0, 1]``.
        n_episodes: the number of episodes.
        seed: seeds the action choices and the env's first ``reset``.
        record_history: keep ``theta`` before every episode and after the last (``theta_history``).

    Returns:
        A :class:`~sutton.pg.PolicyGradientResult` with the fields of :func:`one_step_actor_critic`.

    Raises:
        TypeError: an env, policy or value without the interface.
        ValueError: bad step sizes, ``gamma``, lambdas or ``n_episodes`` (the message names the argument).
        FloatingPointError: ``theta`` or ``w`` became infinite or NaN (a step size is too large).
        EndlessEpisodeError: an episode ran :data:`sutton.envs.MAX_EPISODE_STEPS` steps (no time limit).

    Example:
        >>> from sutton.approximation import LinearValue, SoftmaxLinearPolicy
        >>> from sutton.features import short_corridor_features, tabular_state_features
        >>> from sutton.models import short_corridor
        >>> policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[-1.47, 1.47])
        >>> v = LinearValue(tabular_state_features(4))
        >>> result = actor_critic_traces(short_corridor().to_env(), policy, v, 2**-6, 2**-4, 0.9, 0.9, 1.0, 100, seed=1)
        >>> result.episode_returns.shape, bool(policy.probs(0)[1] > 0.05)
        ((100,), True)
    """
    run = ActorCriticRun("actor_critic_traces", env, policy, value, n_episodes, seed, record_history)
    alpha_theta, alpha_w = check_step_size(alpha_theta, "alpha_theta"), check_step_size(alpha_w, "alpha_w")
    gamma = check_gamma(gamma)
    lambda_theta = check_in_range(lambda_theta, "lambda_theta", 0.0, 1.0)
    lambda_w = check_in_range(lambda_w, "lambda_w", 0.0, 1.0)
    theta, w = policy.theta, value.w  # theta and w as the caller set them (live views)
    for k in range(n_episodes):  # Loop for each episode
        S = run.reset()  # S <- the episode's first state
        z_theta = np.zeros_like(theta)  # z_theta <- 0, the size of theta
        z_w = np.zeros_like(w)  # z_w <- 0, the size of w
        I = 1.0  # I <- 1
        terminated = truncated = False
        while not (terminated or truncated):  # Loop while S is not terminal (nor cut off)
            A = policy.sample(S, run.rng)  # A ~ pi(.|S, theta)
            S_next, R, terminated, truncated = run.step(A)  # Take A; observe S' and R
            # delta <- R + gamma v(S', w) - v(S, w)   (v(S', w) = 0 if S' is terminal; a cut-off S' bootstraps)
            delta = R + (0.0 if terminated else gamma * value.value(S_next)) - value.value(S)
            # z_w <- gamma lambda_w z_w + grad v(S, w)
            z_w *= gamma * lambda_w
            z_w += value.grad(S)
            # z_theta <- gamma lambda_theta z_theta + I grad ln pi(A | S, theta)
            z_theta *= gamma * lambda_theta
            z_theta += I * policy.grad_log_prob(S, A)
            # w <- w + alpha_w delta z_w
            w += (alpha_w * delta) * z_w
            # theta <- theta + alpha_theta delta z_theta
            theta += (alpha_theta * delta) * z_theta
            I *= gamma  # I <- gamma I
            S = S_next  # S <- S'
        check_finite(w, "w", k + 1, "alpha_w", alpha_w)
        check_finite(theta, "theta", k + 1, "alpha_theta", alpha_theta)
        run.end_episode()
    return run.result(w=w.copy())


# ============================================================================ the one-step box's private fast path
#: The fast path's limit on the actor's parameters: beyond a few dozen, numpy's vector updates beat Python's loops.
_FAST_PATH_MAX_PARAMS = 64


def _polynomial_fast_path(policy: Any, value: Any) -> bool:
    """Whether :func:`_one_step_polynomial` applies, and so gives the bits of :func:`one_step_actor_critic`'s loop.

    It takes the package's own linear actor and critic (these exact types), the actor on
    :func:`~sutton.features.per_action_features` and the critic on
    :func:`~sutton.features.state_features` of the same ``[s, (s^2,) (1)]``, and at most
    :data:`_FAST_PATH_MAX_PARAMS` float64 parameters. At least 2 actions and 2 features per
    block keep numpy's ``dot`` on the BLAS calls of ``@`` (it multiplies length-1 operands
    itself).
    """
    if type(policy) is not SoftmaxLinearPolicy or type(value) is not LinearValue:
        return False
    layout, theta = _polynomial_layout(policy.features), policy.theta
    return (layout is not None and layout == _polynomial_layout(value.features)
            and policy.n_actions >= 2 and value.features.n_features >= 2
            and theta.size <= _FAST_PATH_MAX_PARAMS and theta.dtype == value.w.dtype == np.float64)


def _one_step_polynomial(run: ActorCriticRun, policy: Any, value: Any, alpha_theta: float, alpha_w: float,
                         gamma: float, n_episodes: int, seed: Any) -> PolicyGradientResult:
    """The loop of :func:`one_step_actor_critic` for polynomial features: the same floats, fewer numpy calls.

    The box's step makes about a dozen small numpy calls (two feature maps, the sample, two
    values, the eligibility vector, the updates), each costing as much as a dozen float
    operations in Python: on CartPole-v1 they take several times the env's own step. Here:

    * ``x(S', .)`` is copied into a preallocated array (:class:`_BlockFeatures`: the map's own
      numbers, ``[s, (s^2,) (1)]`` in block ``a`` of row ``a`` and ``+0.0`` elsewhere), and
      the critic's ``x(S')`` is its first block;
    * ``w`` and ``theta`` are copied into one array (:class:`_Parameters`: ``theta`` starts at a
      multiple of 64 bytes, so each keeps the alignment of a fresh array) and copied back after
      every episode (and on any exit), so one addition moves both;
    * the three products with the parameters (the preferences ``X theta``, ``x(S') . w`` and
      ``x(S) . w``) reach the same BLAS routines as the box's ``@`` (numpy's ``dot`` and
      ``matmul`` both call ``ddot`` and ``dgemv`` with the same arguments) on arrays of the
      same numbers, so they give the same bits;
    * the rest is the box's float operations in the box's order, in Python: the stable
      softmax and the draw (:func:`sutton.approximation._shifted_exponentials` and
      :func:`~sutton.approximation._pick`; the uniforms of ``run.rng`` in order, drawn 1024 at a
      time when the caller's ``seed`` is not a generator that outlives the run), ``delta``, the
      critic's step ``(alpha_w delta) x(S)`` and the actor's ``(alpha_theta delta) (I g)`` with
      ``g = x(S, A) - sum_b pi(b | S) x(S, b)`` entry by entry (:func:`_actor_steps`; for two
      actions all three are written out in the loop: ``max`` of two is the second only if it is
      larger, ``sum`` of two is ``(0 + e_0) + e_1 = e_0 + e_1`` (Python 3.12's compensated sum
      rounds the exact sum, the same float), and the first action is drawn iff the threshold is
      below ``0.0 + e_0 = e_0``): each column of ``X`` has at most one nonzero entry, so BLAS's
      ``pi X`` is that one product whatever order it sums in, and ``g`` is ``x - pi_A x`` in the
      action's block and ``0 - pi_b x`` in the others, to the sign of a zero (the box's
      ``+0 - (+-0)`` and ``x - x`` are both ``+0``). The map turns a state's ``-0.0`` into
      ``+0.0`` in ``X`` where the copy keeps it; that changes no preference but the sign of a
      zero one, which no softmax sees. The steps reach numpy as the doubles themselves
      (``struct``, not a conversion of a list), and one addition moves ``w`` and ``theta``: the
      box's elementwise additions;
    * ``run.step``'s bookkeeping (the return, the length, the time limit and
      :class:`~sutton.envs.EndlessEpisodeError`) is done inline, and the per-episode
      :func:`~sutton.checks.check_finite` calls run (with their messages) only when a one-call
      test finds a non-finite parameter (a sum of the floats, infinite or NaN if one is).

    ``tests/test_actor_critic.py`` runs both paths and compares theta, w and every episode bit for bit.
    """
    obs_dim, quadratic, bias = _polynomial_layout(policy.features)
    current, following = (_BlockFeatures(obs_dim, policy.n_actions, quadratic, bias) for _ in range(2))
    two_actions = policy.n_actions == 2
    theta, w = policy.theta, value.w
    parameters = _Parameters(theta, w)
    both, th, ww, gap = parameters.both, parameters.theta, parameters.w, parameters.gap
    write, buffer = parameters.write, parameters.buffer
    uniforms = _uniforms(run.rng, in_blocks=not isinstance(seed, (np.random.Generator, np.random.BitGenerator)))
    env_step, time_limit = run._step, run._time_limit  # run.step's, inline below
    limit = time_limit or sutton.envs.MAX_EPISODE_STEPS
    try:
        for k in range(n_episodes):  # Loop for each episode
            x_S = current.set(run.reset())  # S <- the episode's first state (its features)
            I = 1.0  # I <- 1
            t, G = 0, 0.0
            terminated = truncated = False
            while not (terminated or truncated):  # Loop while S is not terminal (nor cut off)
                h = current.X.dot(th).tolist()  # h(S, ., theta)
                if two_actions:  # A ~ pi(.|S, theta), as policy.sample draws it (pi = e / sum(e)), written out
                    h0, h1 = h
                    top = h1 if h1 > h0 else h0  # max(h)
                    e0, e1 = exp(h0 - top), exp(h1 - top)
                    total = e0 + e1  # sum(e)
                    A = 0 if next(uniforms) * total < e0 else 1  # _pick(e, u sum(e))
                else:
                    e = _shifted_exponentials(h)
                    total = sum(e)
                    A = _pick(e, next(uniforms) * total)
                S_next, R, terminated, truncated, _ = env_step(A)  # Take A; observe S' and R (as run.step)
                t += 1
                G += R
                if t >= limit and not (terminated or truncated):
                    if time_limit is None:
                        raise EndlessEpisodeError(run.algorithm, t)
                    truncated = True
                x_next = following.set(S_next)
                # delta <- R + gamma v(S', w) - v(S, w)   (v(S', w) = 0 if S' is terminal; a cut-off S' bootstraps)
                delta = (float(R) + (0.0 if terminated else gamma * float(following.x.dot(ww)))
                         - float(current.x.dot(ww)))
                # w <- w + alpha_w delta grad v(S, w)
                c = alpha_w * delta
                step = []
                add = step.append
                for xm in x_S:
                    add(c * xm)
                step += gap
                # theta <- theta + alpha_theta I delta grad ln pi(A | S, theta): (alpha_theta delta) (I g) by entries
                c = alpha_theta * delta
                if two_actions:  # _actor_steps, written out
                    p0, p1 = e0 / total, e1 / total  # pi(0 | S, theta), pi(1 | S, theta)
                    if A == 0:
                        for xm in x_S:
                            add(c * (I * (xm - p0 * xm)))
                        for xm in x_S:
                            add(c * (I * (0.0 - p1 * xm)))
                    else:
                        for xm in x_S:
                            add(c * (I * (0.0 - p0 * xm)))
                        for xm in x_S:
                            add(c * (I * (xm - p1 * xm)))
                else:
                    step += _actor_steps(c, I, x_S, [e_b / total for e_b in e], A)
                write(buffer, 0, *step)  # the doubles themselves
                both += buffer  # both updates, in one addition
                I *= gamma  # I <- gamma I
                current, following, x_S = following, current, x_next  # S <- S'
            parameters.copy_back()
            if not isfinite(sum(both.tolist())):  # some entry is infinite or NaN (or the sum overflowed)
                check_finite(w, "w", k + 1, "alpha_w", alpha_w)
                check_finite(theta, "theta", k + 1, "alpha_theta", alpha_theta)
            run.record((G, t, bool(terminated)))  # as run.end_episode records it
    finally:
        parameters.copy_back()
    return run.result(w=w.copy())


def _actor_steps(c: float, I: float, x: list[float], pi: list[float], A: int) -> list[float]:
    """``c (I g)`` entry by entry for ``g = x(S, A) - sum_b pi(b | S) x(S, b)``, from ``x = x(S)`` and ``pi(. | S)``.

    ``g`` is ``x - pi_A x`` in block ``A`` and ``0 - pi_b x`` in the others (see :func:`_one_step_polynomial`).
    """
    step = []
    for b, p in enumerate(pi):
        if b == A:
            step += [c * (I * (xm - p * xm)) for xm in x]
        else:
            step += [c * (I * (0.0 - p * xm)) for xm in x]
    return step


class _Parameters:
    """``w`` and ``theta`` copied into one array ``both`` (views ``w``, ``theta``): one addition updates both.

    ``theta`` starts at a multiple of 64 bytes (``gap`` holds the zeros between), so each view
    keeps the alignment of ``both``, a fresh numpy array as ``theta`` and ``w`` are. ``write(buffer,
    0, *floats)`` puts one float per entry of ``both`` into the preallocated array ``buffer`` as
    the doubles themselves, and :meth:`copy_back` writes the views back into the caller's arrays.
    """

    __slots__ = ("both", "theta", "w", "gap", "buffer", "write", "_own")

    def __init__(self, theta: np.ndarray, w: np.ndarray) -> None:
        start = -(-w.size // 8) * 8  # 8 doubles: 64 bytes
        self.both = np.zeros(start + theta.size)
        self.w, self.theta = self.both[:w.size], self.both[start:]
        self.w[...], self.theta[...] = w, theta
        self.gap = [0.0] * (start - w.size)
        self._own = theta, w
        self.buffer = np.zeros_like(self.both)
        self.write = struct.Struct(f"{self.both.size}d").pack_into  # native doubles: the floats' own bits

    def copy_back(self) -> None:
        """Write the current ``theta`` and ``w`` into the caller's arrays."""
        theta, w = self._own
        theta[...], w[...] = self.theta, self.w


def _uniforms(rng: np.random.Generator, in_blocks: bool) -> Iterator[float]:
    """``rng.random()`` again and again: the same numbers, drawn in blocks when ``rng`` is the run's own."""
    while True:
        if in_blocks:
            yield from rng.random(1024).tolist()
        else:
            yield rng.random()


class _BlockFeatures:
    """``per_action_features(s)`` in one preallocated array ``X``, and ``x`` (its first block) ``state_features(s)``.

    ``X`` is a view of a flat array of ``n_actions (n_actions + 1) m`` zeros in which block
    ``a`` of row ``a`` starts at ``a (n_actions + 1) m``: those blocks are the rows of a
    second view, ``blocks``, so one assignment fills every action's block. The bias entries
    are set once.
    """

    __slots__ = ("X", "x", "blocks", "_states", "obs_dim", "quadratic")

    def __init__(self, obs_dim: int, n_actions: int, quadratic: bool, bias: bool) -> None:
        m = obs_dim * (2 if quadratic else 1) + int(bias)
        flat = np.zeros(n_actions * (n_actions + 1) * m)
        self.X = flat[:n_actions * n_actions * m].reshape(n_actions, n_actions * m)
        self.x = self.X[0, :m]
        self.blocks = flat.reshape(n_actions, (n_actions + 1) * m)[:, :m]
        if bias:
            self.blocks[:, -1] = 1.0
        self._states = self.blocks[:, :obs_dim]  # where s goes in every block
        self.obs_dim, self.quadratic = obs_dim, quadratic

    def set(self, s: Any) -> list[float]:
        """Write the features of ``s``; return ``[s, (s^2,) (1)]`` as floats."""
        self._states[...] = s  # float32 or float64 to float64: exact
        if self.quadratic:
            n = self.obs_dim
            s = self.blocks[0, :n]
            self.blocks[:, n:2 * n] = s * s  # as the map squares: in float64
        return self.x.tolist()


# ============================================================================ the plumbing the boxes share
class ActorCriticRun(_Run):
    """The plumbing of an actor-critic run: checks, the generator, env steps and the records.

    Built at the top of a box's body, it checks the env against the policy (Discrete actions
    for a softmax policy, a Box of shape ``(action_dim,)`` for a Gaussian one; observations the
    features accept), the ``value`` interface (``w``, ``value(s)``, ``grad(s)``) and
    ``n_episodes``, makes the run's one generator ``rng`` and draws from it the seed of the env's
    first reset.

    :meth:`step` steps the env below gymnasium's bookkeeping wrappers (:func:`sutton.envs.peel`:
    the same results, without their cost per step) and applies the env's time limit itself:
    ``truncated`` at the limit, and :class:`sutton.envs.EndlessEpisodeError` after
    :data:`sutton.envs.MAX_EPISODE_STEPS` steps when there is none. It sums each episode's
    rewards and counts its steps; :meth:`end_episode` records them (and ``theta``, with
    ``record_history``), and :meth:`result` builds the :class:`~sutton.pg.PolicyGradientResult`.

    Example:
        >>> from sutton.approximation import LinearValue, SoftmaxLinearPolicy
        >>> from sutton.features import bias_features, short_corridor_features
        >>> from sutton.models import short_corridor
        >>> env = short_corridor().to_env(max_episode_steps=2)
        >>> run = ActorCriticRun("demo", env, SoftmaxLinearPolicy(short_corridor_features()),
        ...                      LinearValue(bias_features()), 1, seed=0)
        >>> S = run.reset()
        >>> run.step(0), run.step(0)          # left into the wall, twice: cut off by the time limit
        ((0, -1.0, False, False), (0, -1.0, False, True))
        >>> run.end_episode(); run.result().episode_returns
        array([-2.])
    """

    def __init__(self, algorithm: str, env: gym.Env, policy: Any, value: Any, n_episodes: int,
                 seed: int | np.random.Generator | None, record_history: bool = False) -> None:
        super().__init__(algorithm, env, policy, n_episodes, seed, record_history, value=value)
        if not all(hasattr(value, name) for name in ("w", "value", "grad")):
            raise TypeError(f"{algorithm}: the critic must have w, value(s) and grad(s) "
                            f"(e.g. sutton.approximation.LinearValue), got {value!r}")
        self.algorithm, self.env, self.value = algorithm, env, value
        self._step, self._time_limit = peel(env)
        self._seeded = False
        self._t, self._G, self._ended_terminal = 0, 0.0, False

    def reset(self) -> Any:
        """Start an episode through the whole wrapper stack (the first reset seeded from ``rng``); its first state."""
        S, _ = self.env.reset(seed=None if self._seeded else self.env_seed)
        self._seeded = True
        self._t, self._G, self._ended_terminal = 0, 0.0, False
        return S

    def step(self, A: Any) -> tuple[Any, float, bool, bool]:
        """Take action ``A``: ``(S', R, terminated, truncated)``, with the time limit applied."""
        S_next, R, terminated, truncated, _ = self._step(A)
        self._t += 1
        self._G += R
        self._ended_terminal = bool(terminated)
        if not (terminated or truncated) and self._t >= (self._time_limit or sutton.envs.MAX_EPISODE_STEPS):
            if self._time_limit is None:
                raise EndlessEpisodeError(self.algorithm, self._t)
            truncated = True
        return S_next, float(R), bool(terminated), bool(truncated)

    def end_episode(self) -> None:
        """Record the episode just ended: its return, length and ending (and ``theta``, with ``record_history``)."""
        self.record((self._G, self._t, self._ended_terminal))

    def result(self, **extra: Any) -> PolicyGradientResult:
        """The :class:`~sutton.pg.PolicyGradientResult` of the run so far, with ``value`` and ``extra`` (``w=...``)."""
        return super().result(value=self.value, **extra)
