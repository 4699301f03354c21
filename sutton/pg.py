"""Chapter 13: policy-gradient methods. Softmax policies, REINFORCE with and without a baseline.

The policy is learned directly: ``pi(a | s, theta)`` is a softmax over action preferences
``h(s, a, theta)`` (eq. 13.2), and ``theta`` climbs the gradient of the performance
``J(theta) = v_pi(s_0)``. The policy-gradient theorem (eq. 13.5) says that gradient is an
expectation the agent can sample, ``E[G_t grad ln pi(A_t | S_t, theta)]`` (eq. 13.6-13.8),
which is all REINFORCE needs.

* Feature maps, one :class:`Features` object each: the book's short-corridor features, one-hot
  (tabular) features, and the seed notebook's MountainCar, general linear and per-action
  features.
* Policies with one interface (``theta``, ``probs(s)``, ``sample(s, rng)``,
  ``grad_log_prob(s, a)``): :class:`SoftmaxLinearPolicy` (``h = theta . x(s, a)``,
  eq. 13.3, gradient eq. 13.9) and :class:`SoftmaxMLPPolicy` (``h`` from a
  :class:`sutton.nn.MLP`).
* Baselines: :class:`LinearValue` (``v(s, w) = w . x(s)``) and :class:`MLPValue`.
* Algorithms: :func:`reinforce` (§13.3), :func:`reinforce_with_baseline` (§13.4), and the seed
  notebook's variant :func:`batch_reinforce` (batches of episodes, returns standardised per
  batch, one gradient step per batch; episodes run in parallel on a gymnasium ``VectorEnv``).

Every policy keeps its parameters in one flat vector ``policy.theta`` (the book's
``theta``; for the MLP a view of all its weights), and gradients come as vectors of the same
shape, so the algorithms read exactly like the boxes: ``theta += alpha * G * grad``.

Example:
    >>> from sutton.models import short_corridor
    >>> policy = SoftmaxLinearPolicy(short_corridor_features())
    >>> result = reinforce(short_corridor().to_env(), policy, alpha=2**-10, gamma=1.0, n_episodes=300, seed=0)
    >>> p_right = float(policy.probs(0)[1])
    >>> bool(0.4 < p_right < 0.8)                 # near the best, 2 - sqrt(2) = 0.586
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from sutton.nn import MLP, Optimizer, log_softmax, softmax

__all__ = [
    "Features",
    "short_corridor_features",
    "tabular_features",
    "general_features",
    "per_action_features",
    "mountain_car_velocity_features",
    "mountain_car_2d_features",
    "bias_features",
    "tabular_state_features",
    "state_features",
    "SoftmaxLinearPolicy",
    "SoftmaxMLPPolicy",
    "LinearValue",
    "MLPValue",
    "Episode",
    "PolicyGradientResult",
    "generate_episode",
    "grad_log_softmax",
    "discounted_returns",
    "policy_gradient_estimate",
    "reinforce",
    "reinforce_with_baseline",
    "batch_reinforce",
]

#: The functions a student writes in ``python -m sutton exercise pg``.
EXERCISES = (
    "grad_log_softmax",
    "discounted_returns",
    "policy_gradient_estimate",
    "reinforce",
    "reinforce_with_baseline",
)


# ============================================================================ features
@dataclass(frozen=True)
class Features:
    """A feature map: ``x(s, a)`` for every action at once (policy features) or ``x(s)`` (state features).

    ``features(s)`` returns an array of shape ``(n_actions, n_features)`` for policy features
    (row ``a`` is ``x(s, a)``) or ``(n_features,)`` for state features. It also accepts a
    batch of states and then returns ``(batch, n_actions, n_features)`` or
    ``(batch, n_features)``: the vectorised algorithms rely on it.

    Attributes:
        fn: the map itself, vectorised over leading batch axes.
        n_features: the length ``d`` of each feature vector (the length of ``theta`` or ``w``).
        n_actions: the number of actions for policy features; ``None`` for state features.
        obs_dim: the observations are vectors of this length (a ``Box`` of shape ``(obs_dim,)``);
            ``None`` when the map takes integer states or anything.
        n_states: the observations are integer states ``0 .. n_states - 1``; ``None`` otherwise.
        name: a short name, saved with a policy so that :meth:`SoftmaxLinearPolicy.load` can check it.
    """

    fn: Callable[[Any], np.ndarray]
    n_features: int
    n_actions: int | None = None
    obs_dim: int | None = None
    n_states: int | None = None
    name: str = ""

    def __call__(self, s: Any) -> np.ndarray:
        return self.fn(s)


def _constant_features(matrix: np.ndarray, name: str) -> Features:
    """``x(s, a) = matrix[a]`` whatever the state (for a single state, the matrix itself)."""
    matrix = np.array(matrix, dtype=float)
    matrix.flags.writeable = False

    def fn(s):
        if isinstance(s, (int, np.integer)):
            return matrix
        shape = np.shape(s)
        return matrix if shape == () else np.broadcast_to(matrix, shape + matrix.shape)

    return Features(fn, matrix.shape[1], n_actions=matrix.shape[0], name=name)


def short_corridor_features() -> Features:
    """The book's features for the short corridor (Example 13.1): ``x(s, right) = [1, 0]``, ``x(s, left) = [0, 1]`` in every cell.

    The features cannot tell the cells apart, so ``pi(right | s) = sigmoid(theta_1 - theta_2)``
    is the same everywhere: the best policy in this class is stochastic. Actions are those of
    :func:`sutton.models.short_corridor`: ``left = 0``, ``right = 1``.

    Example:
        >>> short_corridor_features()(2)
        array([[0., 1.],
               [1., 0.]])
    """
    return _constant_features([[0.0, 1.0], [1.0, 0.0]], name="short_corridor")


def tabular_features(n_states: int, n_actions: int) -> Features:
    """One-hot features of the pair (s, a): ``x(s, a) = e_{s * n_actions + a}``.

    With them ``h(s, a, theta) = theta[s, a]``: a table of preferences, the softmax policy of
    a tabular method (and the gradient-bandit algorithm of §2.8 for one state).

    Example:
        >>> tabular_features(2, 2)(1)
        array([[0., 0., 1., 0.],
               [0., 0., 0., 1.]])
    """
    _check_positive_int(n_states, "n_states")
    _check_positive_int(n_actions, "n_actions")
    table = np.eye(n_states * n_actions).reshape(n_states, n_actions, n_states * n_actions)
    table.flags.writeable = False
    return Features(lambda s: table[s], n_states * n_actions, n_actions=n_actions, n_states=n_states,
                    name=f"tabular_{n_states}x{n_actions}")


def general_features(obs_dim: int, n_actions: int, quadratic: bool = False) -> Features:
    """The seed's "general" linear features: ``x(s, a) = [a s_1, ..., a s_k, (a s_1^2, ..., a s_k^2,) 1]``.

    The action enters as its index ``a = 0, 1, ...`` multiplying the observation (and, with
    ``quadratic``, its squares). Two consequences the seed did not remark on: the last
    feature is 1 for *every* action, so it adds the same amount to every preference and
    cancels in the softmax (its gradient is always 0); and the preferences ``h = a (theta . s)``
    are ordered by the action index, so with three actions the middle one is never the most
    likely. :func:`per_action_features` has neither limitation.

    Example:
        >>> general_features(2, 2)(np.array([0.5, -1.0]))
        array([[ 0. , -0. ,  1. ],
               [ 0.5, -1. ,  1. ]])
    """
    _check_positive_int(obs_dim, "obs_dim")
    _check_positive_int(n_actions, "n_actions")
    codes = np.arange(n_actions, dtype=float)[:, None]

    def fn(s):
        s = np.asarray(s, dtype=float)
        parts = [s[..., None, :] * codes]
        if quadratic:
            parts.append((s * s)[..., None, :] * codes)
        parts.append(np.ones(s.shape[:-1] + (n_actions, 1)))
        return np.concatenate(parts, axis=-1)

    d = obs_dim * (2 if quadratic else 1) + 1
    return Features(fn, d, n_actions=n_actions, obs_dim=obs_dim,
                    name=f"general_{obs_dim}_{n_actions}{'_quadratic' if quadratic else ''}")


def per_action_features(obs_dim: int, n_actions: int, quadratic: bool = False, bias: bool = True) -> Features:
    """One block per action: ``x(s, a)`` holds ``[s, (s^2,) 1]`` in block ``a`` and zeros elsewhere.

    Then ``h(s, a, theta) = theta_a . [s, 1]``: every action has its own weights and bias, the
    usual multinomial-logistic (softmax-regression) policy.

    Example:
        >>> per_action_features(1, 2)(np.array([3.0]))
        array([[3., 1., 0., 0.],
               [0., 0., 3., 1.]])
    """
    _check_positive_int(obs_dim, "obs_dim")
    _check_positive_int(n_actions, "n_actions")
    eye = np.eye(n_actions)
    m = obs_dim * (2 if quadratic else 1) + int(bias)

    def fn(s):
        s = np.asarray(s, dtype=float)
        parts = [s] + ([s * s] if quadratic else []) + ([np.ones(s.shape[:-1] + (1,))] if bias else [])
        base = np.concatenate(parts, axis=-1)
        return np.einsum("...m,ab->...abm", base, eye).reshape(s.shape[:-1] + (n_actions, n_actions * m))

    return Features(fn, n_actions * m, n_actions=n_actions, obs_dim=obs_dim,
                    name=f"per_action_{obs_dim}_{n_actions}{'_quadratic' if quadratic else ''}{'' if bias else '_nobias'}")


#: MountainCar's actions push left, not at all, right; the seed coded them -1, 0, +1.
_MOUNTAIN_CAR_CODES = np.array([-1.0, 0.0, 1.0])


def mountain_car_velocity_features() -> Features:
    """The seed's one-feature MountainCar policy: ``x(s, a) = a * sign(velocity)`` with ``a`` coded -1, 0, +1.

    So ``h = theta * a * sign(v)``: for ``theta > 0`` the car prefers to push the way it is
    already moving (building up momentum), and the larger ``theta`` the more surely.

    Example:
        >>> mountain_car_velocity_features()(np.array([-0.5, 0.01])).ravel()
        array([-1.,  0.,  1.])
    """
    def fn(s):
        s = np.asarray(s, dtype=float)
        return (_MOUNTAIN_CAR_CODES[:, None] * np.sign(s[..., 1])[..., None, None])

    return Features(fn, 1, n_actions=3, obs_dim=2, name="mountain_car_velocity")


def mountain_car_2d_features() -> Features:
    """The seed's two-feature MountainCar policy: ``x(s, a) = a * [sign(velocity), l(position)]``.

    ``l(p) = (p + 0.5)^2`` for ``p < -0.5`` and 0 otherwise, the seed's "left measure": it is
    non-zero only far up the left slope, where turning round pays.

    Example:
        >>> mountain_car_2d_features()(np.array([-0.7, 0.01]))
        array([[-1.  , -0.04],
               [ 0.  ,  0.  ],
               [ 1.  ,  0.04]])
    """
    def fn(s):
        s = np.asarray(s, dtype=float)
        p, v = s[..., 0], s[..., 1]
        left = np.where(p < -0.5, (p + 0.5) ** 2, 0.0)
        base = np.stack([np.sign(v), left], axis=-1)
        return _MOUNTAIN_CAR_CODES[:, None] * base[..., None, :]

    return Features(fn, 2, n_actions=3, obs_dim=2, name="mountain_car_2d")


def bias_features() -> Features:
    """The state feature ``x(s) = [1]``: ``v(s, w) = w``, one number for every state (the book's short-corridor baseline).

    Example:
        >>> bias_features()(3)
        array([1.])
    """
    one = np.ones(1)
    one.flags.writeable = False
    def fn(s):
        return one if isinstance(s, (int, np.integer)) or np.shape(s) == () else np.ones(np.shape(s) + (1,))

    return Features(fn, 1, name="bias")


def tabular_state_features(n_states: int) -> Features:
    """One-hot state features ``x(s) = e_s``: ``v(s, w) = w[s]``, a table of values.

    Example:
        >>> tabular_state_features(3)(1)
        array([0., 1., 0.])
    """
    _check_positive_int(n_states, "n_states")
    table = np.eye(n_states)
    table.flags.writeable = False
    return Features(lambda s: table[s], n_states, n_states=n_states, name=f"tabular_state_{n_states}")


def state_features(obs_dim: int, quadratic: bool = False, bias: bool = True) -> Features:
    """State features for vector observations: ``x(s) = [s, (s^2,) 1]``.

    Example:
        >>> state_features(2)(np.array([0.5, -1.0]))
        array([ 0.5, -1. ,  1. ])
    """
    _check_positive_int(obs_dim, "obs_dim")

    def fn(s):
        s = np.asarray(s, dtype=float)
        parts = [s] + ([s * s] if quadratic else []) + ([np.ones(s.shape[:-1] + (1,))] if bias else [])
        return np.concatenate(parts, axis=-1)

    d = obs_dim * (2 if quadratic else 1) + int(bias)
    return Features(fn, d, obs_dim=obs_dim, name=f"state_{obs_dim}{'_quadratic' if quadratic else ''}")


# ============================================================================ policies
def grad_log_softmax(X: np.ndarray, theta: np.ndarray, a: int) -> np.ndarray:
    """``grad_theta ln pi(a | s, theta)`` of the linear softmax policy (eq. 13.9).

    With preferences ``h(s, b, theta) = theta . x(s, b)`` (eq. 13.3) and
    ``pi(b | s) = softmax(h)_b`` (eq. 13.2), the eligibility vector is

        grad ln pi(a | s, theta) = x(s, a) - sum_b pi(b | s, theta) x(s, b):

    the chosen action's features minus their expectation under the policy.

    Steps:
        1. Preferences ``h = X theta``, one per action.
        2. Probabilities ``pi = softmax(h)``, computed stably (subtract ``max h`` before
           exponentiating, so preferences of 1e4 do not overflow).
        3. Return ``X[a] - pi X``.

    Args:
        X: the features of one state, shape ``(n_actions, d)``; row ``b`` is ``x(s, b)``.
        theta: the policy parameters, shape ``(d,)``.
        a: the action taken.

    Returns:
        The gradient, shape ``(d,)``.

    Example:
        >>> grad_log_softmax(np.eye(2), np.zeros(2), 1)
        array([-0.5,  0.5])
    """
    h = X @ theta  # 1. preferences
    pi = _softmax_vector(h)  # 2. stable softmax
    return X[a] - pi @ X  # 3. x(s, a) - sum_b pi(b|s) x(s, b)


def _softmax_vector(h: np.ndarray) -> np.ndarray:
    """Stable softmax of one vector of preferences with scalar math (a few actions: faster than numpy's per-call overhead)."""
    values = h.tolist()
    top = max(values)
    e = [math.exp(x - top) for x in values]  # every term in (0, 1]: no overflow
    total = sum(e)
    return np.array([x / total for x in e])


def _sample_preferences(h: list[float], u: float) -> int:
    """The action drawn by the uniform ``u`` from ``softmax(h)``, in scalar math (zero-probability actions never)."""
    top = max(h)
    e = [math.exp(x - top) for x in h]
    threshold = u * sum(e)
    cumulative = 0.0
    for a, x in enumerate(e):
        cumulative += x
        if threshold < cumulative:
            return a
    return len(e) - 1


def _sample_index(p: np.ndarray, u: float) -> int:
    """The action whose cumulative-probability interval contains ``u * total`` (zero-probability actions never)."""
    c = np.cumsum(p)
    return min(int(np.searchsorted(c, u * c[-1], side="right")), p.shape[-1] - 1)


class _Policy:
    """What every policy shares: sampling from ``probs`` and the interface checks."""

    theta: np.ndarray
    n_actions: int

    def probs(self, s: Any) -> np.ndarray:  # pragma: no cover - defined by subclasses
        raise NotImplementedError

    def sample(self, s: Any, rng: np.random.Generator) -> int:
        """An action drawn from ``pi(. | s, theta)`` with one uniform number from ``rng``."""
        return _sample_index(self.probs(s), rng.random())

    def sample_batch(self, states: Any, rng: np.random.Generator) -> np.ndarray:
        """One action per state of a batch (shape ``(n,)``), from ``n`` uniform numbers of ``rng``."""
        P = self.probs(states)
        c = np.cumsum(P, axis=-1)
        u = rng.random(P.shape[0]) * c[:, -1]
        return np.minimum((c <= u[:, None]).sum(axis=1), self.n_actions - 1)

    @property
    def n_params(self) -> int:
        """The number of parameters, ``len(theta)``."""
        return self.theta.size


class SoftmaxLinearPolicy(_Policy):
    """Softmax in action preferences linear in features (§13.1, eq. 13.2-13.3, gradient eq. 13.9).

    ``h(s, a, theta) = theta . x(s, a)`` and ``pi(a | s, theta) = exp(h_a) / sum_b exp(h_b)``,
    computed stably: the largest preference is subtracted before exponentiating, so
    preferences of 1e4 give probabilities of exactly 0 and 1 instead of ``inf / inf`` (the
    seed's ``np.exp(h)`` overflowed). The policy is changed in place by the algorithms.

    Args:
        features: a policy :class:`Features` map (with ``n_actions``).
        n_actions: optional; checked against ``features.n_actions``.
        theta: initial parameters, shape ``(features.n_features,)``; zeros (the uniform
            policy) when omitted. Copied.

    Raises:
        TypeError: ``features`` is not a policy :class:`Features` map.
        ValueError: ``theta`` of the wrong shape or not finite; ``n_actions`` disagrees.

    Example:
        >>> policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[0.0, np.log(3.0)])
        >>> policy.probs(0).round(3)              # [left, right]
        array([0.75, 0.25])
        >>> policy.grad_log_prob(0, 1).round(3)
        array([ 0.75, -0.75])
    """

    def __init__(self, features: Features, n_actions: int | None = None, theta: Sequence[float] | np.ndarray | None = None) -> None:
        if not isinstance(features, Features) or features.n_actions is None:
            raise TypeError(
                "SoftmaxLinearPolicy needs policy features x(s, a), a sutton.pg.Features with n_actions "
                f"(e.g. sutton.pg.tabular_features(n_states, n_actions)), got {features!r}"
            )
        if n_actions is not None and n_actions != features.n_actions:
            raise ValueError(f"n_actions={n_actions} but the features are for {features.n_actions} actions")
        self.features = features
        self.n_actions = features.n_actions
        self.theta = _initial_parameters(theta, features.n_features, "theta")

    def preferences(self, s: Any) -> np.ndarray:
        """``h(s, ., theta)``: shape ``(n_actions,)``, or ``(batch, n_actions)`` for a batch of states."""
        return self.features(s) @ self.theta

    def probs(self, s: Any) -> np.ndarray:
        """``pi(. | s, theta)``: shape ``(n_actions,)``, or ``(batch, n_actions)`` for a batch."""
        return softmax(self.features(s) @ self.theta)

    def log_probs(self, s: Any) -> np.ndarray:
        """``ln pi(. | s, theta)``, finite even where a probability underflows to 0."""
        return log_softmax(self.features(s) @ self.theta)

    def sample(self, s: Any, rng: np.random.Generator) -> int:
        """An action drawn from ``pi(. | s, theta)`` for one state, with one uniform number from ``rng``."""
        h = self.features(s) @ self.theta
        if h.ndim != 1:
            raise ValueError(f"sample takes one state (got preferences of shape {h.shape}); use sample_batch")
        return _sample_preferences(h.tolist(), rng.random())

    def grad_log_prob(self, s: Any, a: int) -> np.ndarray:
        """``grad_theta ln pi(a | s, theta)`` (eq. 13.9), shape ``(n_params,)``; see :func:`grad_log_softmax`."""
        return grad_log_softmax(self.features(s), self.theta, a)

    def weighted_grad_log_prob(self, states: Any, actions: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_i weights[i] * grad ln pi(actions[i] | states[i], theta)`` for a batch, in a few numpy calls."""
        X = self.features(states)  # (n, A, d)
        P = softmax(X @ self.theta)  # (n, A)
        n = X.shape[0]
        eligibility = X[np.arange(n), actions] - np.einsum("na,nad->nd", P, X)
        return np.asarray(weights, dtype=float) @ eligibility

    def copy(self) -> "SoftmaxLinearPolicy":
        """An independent policy with the same features and a copy of ``theta``."""
        return SoftmaxLinearPolicy(self.features, theta=self.theta)

    def save(self, path: str | Path) -> Path:
        """Write ``theta`` and the features' name to an ``.npz`` file (no pickle); returns the path."""
        path = _npz_path(path)
        np.savez(path, kind=np.array("SoftmaxLinearPolicy"), theta=self.theta,
                 features=np.array(self.features.name), n_actions=np.array(self.n_actions))
        return path

    @classmethod
    def load(cls, path: str | Path, features: Features) -> "SoftmaxLinearPolicy":
        """Read a policy written by :meth:`save`; ``features`` must be the same map (checked by name and size)."""
        with np.load(path, allow_pickle=False) as data:
            if str(data.get("kind", "")) != "SoftmaxLinearPolicy":
                raise ValueError(f"{path} is not a saved SoftmaxLinearPolicy")
            if str(data["features"]) != features.name:
                raise ValueError(f"{path} was saved with features {str(data['features'])!r}, not {features.name!r}")
            return cls(features, int(data["n_actions"]), theta=data["theta"])

    def __repr__(self) -> str:
        return f"SoftmaxLinearPolicy(features={self.features.name!r}, n_actions={self.n_actions}, n_params={self.n_params})"


class SoftmaxMLPPolicy(_Policy):
    """Softmax in action preferences computed by a neural network (§13.1: "h could be computed by a deep network").

    ``h(s, ., theta)`` are the logits of a :class:`sutton.nn.MLP` with layers
    ``(obs_dim, *hidden, n_actions)``; ``theta`` is the network's flat parameter vector
    (``net.flat_params``, a live view), and ``grad ln pi(a | s)`` is backprop of
    ``e_a - pi(. | s)`` from the logits.

    Args:
        obs_dim: the length of an observation vector.
        n_actions: the number of actions.
        hidden: the hidden-layer widths, e.g. ``(3,)`` (the seed's "simple") or ``(5, 5)``
            (its "complex").
        activation: the hidden activation (see :data:`sutton.nn.ACTIVATIONS`).
        init: the weight initialisation (see :class:`sutton.nn.MLP`); Keras' default
            ``"glorot_uniform"`` reproduces the seed.
        seed: seeds the initial weights.
        net: an existing softmax :class:`sutton.nn.MLP` to use instead of building one.

    Example:
        >>> policy = SoftmaxMLPPolicy(4, 2, hidden=(8,), seed=0)
        >>> p = policy.probs(np.ones(4))
        >>> p.shape, bool(np.isclose(p.sum(), 1.0)), policy.grad_log_prob(np.ones(4), 0).shape
        ((2,), True, (58,))
    """

    def __init__(self, obs_dim: int | None = None, n_actions: int | None = None, hidden: Sequence[int] = (16,),
                 activation: str = "relu", init: str | None = None, seed: int | np.random.Generator | None = None,
                 net: MLP | None = None) -> None:
        if net is None:
            _check_positive_int(obs_dim, "obs_dim")
            _check_positive_int(n_actions, "n_actions")
            net = MLP((obs_dim, *hidden, n_actions), activation=activation, output="softmax", seed=seed, init=init)
        elif not isinstance(net, MLP) or net.output != "softmax":
            raise TypeError(f"net must be a sutton.nn.MLP with output='softmax', got {net!r}")
        self.net = net
        self.obs_dim = net.sizes[0]
        self.n_actions = net.sizes[-1]
        self.theta = net.flat_params

    def probs(self, s: Any) -> np.ndarray:
        """``pi(. | s, theta)``: shape ``(n_actions,)``, or ``(batch, n_actions)`` for a batch."""
        return self.net.predict(s)

    def log_probs(self, s: Any) -> np.ndarray:
        """``ln pi(. | s, theta)``, finite even where a probability underflows to 0."""
        return log_softmax(self.net.predict(s, logits=True))

    def grad_log_prob(self, s: Any, a: int) -> np.ndarray:
        """``grad_theta ln pi(a | s, theta)``: backprop of ``e_a - pi`` from the logits, shape ``(n_params,)``."""
        logits = self.net.forward(s, logits=True)
        g = -softmax(logits)
        g[a] += 1.0
        return self.net.backward_flat(g, wrt="logits")

    def weighted_grad_log_prob(self, states: Any, actions: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_i weights[i] * grad ln pi(actions[i] | states[i], theta)``: one forward and one backward pass."""
        logits = self.net.forward(np.asarray(states, dtype=float), logits=True)
        weights = np.asarray(weights, dtype=float)
        g = -softmax(logits) * weights[:, None]
        g[np.arange(len(g)), actions] += weights
        return self.net.backward_flat(g, wrt="logits")

    def copy(self) -> "SoftmaxMLPPolicy":
        """An independent policy with a copy of the network."""
        return SoftmaxMLPPolicy(net=self.net.copy())

    def save(self, path: str | Path) -> Path:
        """Write the network to an ``.npz`` file (no pickle); returns the path."""
        path = _npz_path(path)
        np.savez(path, kind=np.array("SoftmaxMLPPolicy"), **self.net.arrays())
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SoftmaxMLPPolicy":
        """Read a policy written by :meth:`save`; the parameters are bit-identical."""
        with np.load(path, allow_pickle=False) as data:
            if str(data.get("kind", "")) != "SoftmaxMLPPolicy":
                raise ValueError(f"{path} is not a saved SoftmaxMLPPolicy")
            return cls(net=MLP.from_arrays(data))

    def __repr__(self) -> str:
        return f"SoftmaxMLPPolicy(sizes={self.net.sizes}, activation={self.net.activation!r}, n_params={self.n_params})"


# ============================================================================ baselines
class LinearValue:
    """A linear state-value estimate ``v(s, w) = w . x(s)`` (§9.4), used as a baseline (§13.4).

    Args:
        features: a state :class:`Features` map (``n_actions`` is ``None``).
        w: initial weights, shape ``(features.n_features,)``; zeros when omitted. Copied.

    Example:
        >>> v = LinearValue(bias_features(), w=[-3.0])
        >>> v.value(0), v.grad(0)
        (-3.0, array([1.]))
    """

    def __init__(self, features: Features, w: Sequence[float] | np.ndarray | None = None) -> None:
        if not isinstance(features, Features) or features.n_actions is not None:
            raise TypeError(
                "LinearValue needs state features x(s), a sutton.pg.Features without n_actions "
                f"(e.g. sutton.pg.bias_features()), got {features!r}"
            )
        self.features = features
        self.w = _initial_parameters(w, features.n_features, "w")

    def value(self, s: Any) -> float | np.ndarray:
        """``v(s, w)``: a float for one state, an array for a batch."""
        v = self.features(s) @ self.w
        return float(v) if np.ndim(v) == 0 else v

    def grad(self, s: Any) -> np.ndarray:
        """``grad_w v(s, w) = x(s)``."""
        return self.features(s)

    @property
    def n_params(self) -> int:
        return self.w.size


class MLPValue:
    """A neural state-value estimate ``v(s, w)``: a :class:`sutton.nn.MLP` with one linear output.

    ``w`` is the network's flat parameter vector (a live view).

    Example:
        >>> v = MLPValue(4, hidden=(8,), seed=0)
        >>> isinstance(v.value(np.ones(4)), float), v.grad(np.ones(4)).shape
        (True, (49,))
    """

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (16,), activation: str = "relu",
                 init: str | None = None, seed: int | np.random.Generator | None = None) -> None:
        _check_positive_int(obs_dim, "obs_dim")
        self.net = MLP((obs_dim, *hidden, 1), activation=activation, output=None, seed=seed, init=init)
        self.w = self.net.flat_params

    def value(self, s: Any) -> float | np.ndarray:
        """``v(s, w)``: a float for one state, an array for a batch."""
        v = self.net.predict(s)[..., 0]
        return float(v) if np.ndim(v) == 0 else v

    def grad(self, s: Any) -> np.ndarray:
        """``grad_w v(s, w)`` for one state, by backprop."""
        self.net.forward(s)
        return self.net.backward_flat(np.ones(1))

    @property
    def n_params(self) -> int:
        return self.w.size


# ============================================================================ episodes and returns
@dataclass(frozen=True)
class Episode:
    """One episode ``S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T``.

    Attributes:
        states: ``S_0 .. S_{T-1}`` (a list: ints or observation arrays).
        actions: ``A_0 .. A_{T-1}``, shape ``(T,)``.
        rewards: ``R_1 .. R_T``, shape ``(T,)``.
        terminated: the episode reached a terminal state (``False``: it was truncated).
        last_state: ``S_T``, the state where it ended.
    """

    states: list
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    last_state: Any

    def __len__(self) -> int:
        return len(self.actions)


def generate_episode(env: gym.Env, policy: Any, rng: np.random.Generator, seed: int | None = None) -> Episode:
    """Run one episode of ``policy`` in ``env`` (the first line of the REINFORCE boxes).

    The episode ends when the env says ``terminated`` or ``truncated``; an env whose episodes
    might never end should be wrapped in ``gymnasium.wrappers.TimeLimit``.

    Args:
        env: a gymnasium env with a ``Discrete`` action space.
        policy: chooses ``A_t = policy.sample(S_t, rng)``.
        rng: the random generator for the actions.
        seed: passed to ``env.reset`` (give it for the first episode only, then ``None``).

    Example:
        >>> from sutton.models import short_corridor
        >>> policy = SoftmaxLinearPolicy(short_corridor_features())
        >>> episode = generate_episode(short_corridor().to_env(), policy, np.random.default_rng(0), seed=0)
        >>> episode.terminated, len(episode) == -episode.rewards.sum()
        (True, np.True_)
    """
    s, _ = env.reset(seed=seed)
    states, actions, rewards = [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        a = policy.sample(s, rng)
        s_next, r, terminated, truncated, _ = env.step(a)
        states.append(s)
        actions.append(a)
        rewards.append(r)
        s = s_next
    return Episode(states, np.array(actions, dtype=np.intp), np.array(rewards, dtype=float), bool(terminated), s)


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """The return from every step: ``G_t = sum_{k=t+1}^{T} gamma^(k-t-1) R_k`` (eq. 3.8), for ``t = 0 .. T-1``.

    Computed backwards with ``G_t = R_{t+1} + gamma G_{t+1}`` (eq. 3.9) and ``G_T = 0``: one
    pass instead of one sum per step.

    Args:
        rewards: ``R_1 .. R_T``, shape ``(T,)``.
        gamma: the discount rate in ``[0, 1]``.

    Returns:
        ``G_0 .. G_{T-1}``, shape ``(T,)``.

    Example:
        >>> discounted_returns(np.array([1.0, 0.0, 2.0]), 0.5)
        array([1.5, 1. , 2. ])
    """
    rewards = np.asarray(rewards, dtype=float)
    G = np.empty_like(rewards)
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g  # G_t = R_{t+1} + gamma G_{t+1}
        G[t] = g
    return G


def policy_gradient_estimate(policy: Any, episode: Episode, gamma: float, value: Any = None) -> np.ndarray:
    """The REINFORCE estimate of ``grad J(theta)`` from one episode, with ``theta`` held fixed.

    ``sum_t gamma^t (G_t - b(S_t)) grad ln pi(A_t | S_t, theta)`` with the baseline
    ``b(s) = value.value(s)``, or ``b = 0`` without one. Its expectation is the true gradient
    of ``J(theta) = v_pi(S_0)`` whatever the baseline (eq. 13.10-13.11); a good baseline
    lowers its variance. REINFORCE applies the same terms one step at a time, updating
    ``theta`` between them.

    Steps:
        1. ``G_t`` for every step (:func:`discounted_returns`).
        2. Subtract the baseline ``b(S_t)`` when one is given.
        3. Sum ``gamma^t (G_t - b) grad ln pi(A_t | S_t, theta)`` over the steps.

    Args:
        policy: a policy with ``grad_log_prob(s, a)`` and ``theta``.
        episode: an :class:`Episode` generated with this policy.
        gamma: the discount rate.
        value: optional baseline with ``value(s)``.

    Returns:
        The estimate, shaped like ``policy.theta``.

    Example:
        >>> from sutton.models import short_corridor
        >>> policy = SoftmaxLinearPolicy(short_corridor_features())
        >>> episode = Episode([0], np.array([1]), np.array([-1.0]), True, 1)   # one step, right
        >>> policy_gradient_estimate(policy, episode, 1.0)
        array([-0.5,  0.5])
    """
    G = discounted_returns(episode.rewards, gamma)  # 1.
    estimate = np.zeros_like(policy.theta)
    discount = 1.0
    for t, (s, a) in enumerate(zip(episode.states, episode.actions)):
        advantage = G[t] - (value.value(s) if value is not None else 0.0)  # 2.
        estimate += discount * advantage * policy.grad_log_prob(s, a)  # 3.
        discount *= gamma
    return estimate


# ============================================================================ results
@dataclass(frozen=True)
class PolicyGradientResult:
    """What the policy-gradient algorithms return.

    Attributes:
        policy: the trained policy (the object passed in, trained in place).
        theta: a copy of its final parameters.
        episode_returns: the undiscounted return (sum of rewards) of each episode.
        episode_lengths: the number of steps of each episode.
        episode_terminated: whether each episode terminated (``False``: truncated).
        value: the trained baseline (:func:`reinforce_with_baseline`), else ``None``.
        w: a copy of the baseline's final weights, else ``None``.
        theta_history: with ``record_history``: ``theta`` before every update and at the end,
            shape ``(n_updates + 1, n_params)``; else ``None``.
    """

    policy: Any
    theta: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    episode_terminated: np.ndarray
    value: Any = None
    w: np.ndarray | None = None
    theta_history: np.ndarray | None = None


# ============================================================================ REINFORCE
def reinforce(
    env: gym.Env,
    policy: Any,
    alpha: float,
    gamma: float,
    n_episodes: int,
    seed: int | np.random.Generator | None = None,
    record_history: bool = False,
) -> PolicyGradientResult:
    """§13.3, REINFORCE: Monte-Carlo Policy-Gradient Control (episodic) for pi*.

    After each episode, walk through its steps and move ``theta`` along the sampled
    policy gradient of each one (eq. 13.8), discounted by ``gamma^t``.

    Pseudocode (the book's box, in other words):
        1. Start from the policy's current ``theta`` (the caller chose it).
        2. Repeat for each episode:
            a. Generate an episode ``S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T`` with
               ``pi(. | ., theta)``.
            b. For each step ``t = 0, 1, ..., T-1``:
                i.  ``G <- sum_{k=t+1}^{T} gamma^(k-t-1) R_k``, the return from step t;
                ii. ``theta <- theta + alpha gamma^t G grad ln pi(A_t | S_t, theta)``.

    Departures: the returns of step (i) are computed for all t at once by the backward
    recursion ``G_t = R_{t+1} + gamma G_{t+1}`` (the same numbers in O(T)). A truncated
    episode (a time limit) is used as if it had ended there: plain REINFORCE has no value
    estimate to bootstrap from (:func:`reinforce_with_baseline` does).

    Args:
        env: a gymnasium env with a ``Discrete`` action space whose episodes end.
        policy: a policy (:class:`SoftmaxLinearPolicy`, :class:`SoftmaxMLPPolicy`), trained in place.
        alpha: the step size, > 0.
        gamma: the discount rate in ``[0, 1]``.
        n_episodes: the number of episodes.
        seed: seeds the action choices and the env's first ``reset``.
        record_history: keep ``theta`` before every episode (``theta_history``).

    Returns:
        A :class:`PolicyGradientResult`.

    Raises:
        TypeError: an env without a ``Discrete`` action space, or a policy without the interface.
        ValueError: bad ``alpha``, ``gamma``, ``n_episodes``, or a policy for another number of actions.
        FloatingPointError: ``theta`` became infinite or NaN (the step size is too large).

    Example:
        >>> from sutton.models import short_corridor
        >>> policy = SoftmaxLinearPolicy(short_corridor_features(), theta=[-1.47, 1.47])
        >>> result = reinforce(short_corridor().to_env(), policy, alpha=2**-12, gamma=1.0, n_episodes=50, seed=1)
        >>> result.episode_returns.shape, bool(policy.probs(0)[1] > 0.05)   # right has become likelier
        ((50,), True)
    """
    _check_env(env, policy, "reinforce")
    alpha = _check_step_size(alpha, "alpha")
    gamma = _check_gamma(gamma)
    _check_positive_int(n_episodes, "n_episodes")
    rng = np.random.default_rng(seed)
    first_seed = int(rng.integers(2**31))
    theta = policy.theta  # 1. (a live view: updating it updates the policy)
    returns, lengths = np.zeros(n_episodes), np.zeros(n_episodes, dtype=np.intp)
    terminated = np.zeros(n_episodes, dtype=bool)
    history = [theta.copy()] if record_history else None
    for episode_index in range(n_episodes):  # 2. Repeat for each episode
        # a. Generate an episode following pi(.|., theta)
        episode = generate_episode(env, policy, rng, seed=first_seed if episode_index == 0 else None)
        # b.i. The return G_t of every step (backward recursion, equal to the box's sum)
        G = discounted_returns(episode.rewards, gamma)
        # b. Loop for each step of the episode, t = 0, 1, ..., T-1
        discount = 1.0  # gamma^t
        for t in range(len(episode)):
            # b.ii. theta <- theta + alpha gamma^t G grad ln pi(A_t | S_t, theta)
            theta += (alpha * discount * G[t]) * policy.grad_log_prob(episode.states[t], episode.actions[t])
            discount *= gamma
        _check_finite(theta, "theta", episode_index, "alpha", alpha)
        returns[episode_index] = episode.rewards.sum()
        lengths[episode_index] = len(episode)
        terminated[episode_index] = episode.terminated
        if record_history:
            history.append(theta.copy())
    return PolicyGradientResult(
        policy=policy, theta=theta.copy(), episode_returns=returns, episode_lengths=lengths,
        episode_terminated=terminated, theta_history=np.array(history) if record_history else None,
    )


def reinforce_with_baseline(
    env: gym.Env,
    policy: Any,
    value: Any,
    alpha_theta: float,
    alpha_w: float,
    gamma: float,
    n_episodes: int,
    seed: int | np.random.Generator | None = None,
    record_history: bool = False,
    bootstrap_truncated: bool = True,
) -> PolicyGradientResult:
    """§13.4, REINFORCE with Baseline (episodic), for estimating pi_theta ≈ pi*.

    As :func:`reinforce`, but each step's return is compared with a learned state value
    ``v(S_t, w)``: the policy moves by ``G_t - v(S_t, w)`` (better or worse than usual from
    here) instead of ``G_t``, which leaves the expected update unchanged (eq. 13.10) and lowers
    its variance. The value is learned by gradient Monte Carlo (§9.3) on the same returns.

    Pseudocode (the book's box, in other words):
        1. Start from the policy's ``theta`` and the baseline's ``w`` (the caller chose them).
        2. Repeat for each episode:
            a. Generate an episode ``S_0, A_0, R_1, ..., S_{T-1}, A_{T-1}, R_T`` with
               ``pi(. | ., theta)``.
            b. For each step ``t = 0, 1, ..., T-1``:
                i.   ``G <- sum_{k=t+1}^{T} gamma^(k-t-1) R_k``;
                ii.  ``delta <- G - v(S_t, w)``;
                iii. ``w <- w + alpha_w delta grad v(S_t, w)``;
                iv.  ``theta <- theta + alpha_theta gamma^t delta grad ln pi(A_t | S_t, theta)``.

    Departures: the returns are computed once by the backward recursion (the same numbers).
    When an episode is *truncated* (a time limit, not a terminal state) and
    ``bootstrap_truncated`` is set, each ``G_t`` is completed with
    ``gamma^(T-t) v(S_T, w)``, the value of the state where it was cut off (with ``w`` as it
    was at the end of the episode); the box assumes episodes that terminate.

    Args:
        env: a gymnasium env with a ``Discrete`` action space whose episodes end.
        policy: a policy, trained in place.
        value: a baseline with ``w``, ``value(s)`` and ``grad(s)`` (:class:`LinearValue`,
            :class:`MLPValue`), trained in place.
        alpha_theta: the policy's step size, > 0.
        alpha_w: the baseline's step size, > 0.
        gamma: the discount rate in ``[0, 1]``.
        n_episodes: the number of episodes.
        seed: seeds the action choices and the env's first ``reset``.
        record_history: keep ``theta`` before every episode (``theta_history``).
        bootstrap_truncated: complete truncated returns with the baseline (see above).

    Returns:
        A :class:`PolicyGradientResult` with ``value`` and ``w``.

    Raises:
        TypeError: as :func:`reinforce`, or a ``value`` without ``w``, ``value`` and ``grad``.
        ValueError: as :func:`reinforce`, for either step size.
        FloatingPointError: ``theta`` or ``w`` became infinite or NaN (a step size is too large).

    Example:
        >>> from sutton.models import short_corridor
        >>> policy, v = SoftmaxLinearPolicy(short_corridor_features(), theta=[-1.47, 1.47]), LinearValue(bias_features())
        >>> result = reinforce_with_baseline(short_corridor().to_env(), policy, v, 2**-9, 2**-6, 1.0, 300, seed=0)
        >>> bool(0.4 < policy.probs(0)[1] < 0.8), bool(-30 < result.w[0] < -5)
        (True, True)
    """
    _check_env(env, policy, "reinforce_with_baseline")
    if not (hasattr(value, "w") and hasattr(value, "value") and hasattr(value, "grad")):
        raise TypeError(f"value must have w, value(s) and grad(s) (e.g. sutton.pg.LinearValue), got {value!r}")
    alpha_theta = _check_step_size(alpha_theta, "alpha_theta")
    alpha_w = _check_step_size(alpha_w, "alpha_w")
    gamma = _check_gamma(gamma)
    _check_positive_int(n_episodes, "n_episodes")
    rng = np.random.default_rng(seed)
    first_seed = int(rng.integers(2**31))
    theta, w = policy.theta, value.w  # 1. (live views)
    returns, lengths = np.zeros(n_episodes), np.zeros(n_episodes, dtype=np.intp)
    terminated = np.zeros(n_episodes, dtype=bool)
    history = [theta.copy()] if record_history else None
    for episode_index in range(n_episodes):  # 2. Repeat for each episode
        # a. Generate an episode following pi(.|., theta)
        episode = generate_episode(env, policy, rng, seed=first_seed if episode_index == 0 else None)
        T = len(episode)
        # b.i. The return G_t of every step (backward recursion, equal to the box's sum)
        G = discounted_returns(episode.rewards, gamma)
        if bootstrap_truncated and not episode.terminated:
            G = G + gamma ** np.arange(T, 0, -1) * value.value(episode.last_state)  # departure: see docstring
        # b. Loop for each step of the episode, t = 0, 1, ..., T-1
        discount = 1.0  # gamma^t
        for t in range(T):
            s, a = episode.states[t], episode.actions[t]
            # b.ii. delta <- G - v(S_t, w)
            delta = G[t] - value.value(s)
            # b.iii. w <- w + alpha_w delta grad v(S_t, w)
            w += (alpha_w * delta) * value.grad(s)
            # b.iv. theta <- theta + alpha_theta gamma^t delta grad ln pi(A_t | S_t, theta)
            theta += (alpha_theta * discount * delta) * policy.grad_log_prob(s, a)
            discount *= gamma
        _check_finite(w, "w", episode_index, "alpha_w", alpha_w)
        _check_finite(theta, "theta", episode_index, "alpha_theta", alpha_theta)
        returns[episode_index] = episode.rewards.sum()
        lengths[episode_index] = T
        terminated[episode_index] = episode.terminated
        if record_history:
            history.append(theta.copy())
    return PolicyGradientResult(
        policy=policy, theta=theta.copy(), episode_returns=returns, episode_lengths=lengths,
        episode_terminated=terminated, value=value, w=w.copy(),
        theta_history=np.array(history) if record_history else None,
    )


# ============================================================================ the seed's batch variant
def batch_reinforce(
    env: gym.Env | gym.vector.VectorEnv,
    policy: Any,
    alpha: float | None,
    gamma: float,
    n_batches: int,
    batch_size: int = 100,
    *,
    standardize: bool = True,
    discount_gradient: bool = True,
    reduction: str = "sum",
    optimizer: Optimizer | None = None,
    exploration_noise: float = 0.0,
    callback: Callable[[int, Any, np.ndarray, np.ndarray, np.random.Generator], None] | None = None,
    seed: int | np.random.Generator | None = None,
    record_history: bool = False,
) -> PolicyGradientResult:
    """The seed notebook's REINFORCE: batches of episodes, standardised returns, one gradient step per batch.

    Not a box of the book. Every batch runs ``batch_size`` episodes with the same ``theta``,
    standardises all their returns together (subtract the batch mean, divide by the standard
    deviation: a crude baseline, §13.4, and a rescaling), and takes a single step along
    ``sum_t weight_t grad ln pi(A_t | S_t, theta)`` summed (or averaged) over every step of
    the batch. The seed's linear agents summed with the ``gamma^t`` factor and plain gradient
    ascent; its Keras agents averaged (a sample-weighted cross-entropy loss) without
    ``gamma^t``, with RMSprop.

    Pseudocode:
        1. Repeat for each batch:
            a. Generate ``batch_size`` episodes with ``pi(. | ., theta)`` (in parallel on a
               ``VectorEnv``: each sub-env contributes one episode per round).
            b. ``G_t`` for every step of every episode; if ``standardize``, replace each by
               ``(G_t - mean) / std`` over the batch (skipping the division when std = 0).
            c. ``g <- sum over all steps of [gamma^t] G_t grad ln pi(A_t | S_t, theta)``,
               divided by the number of steps if ``reduction == "mean"``.
            d. ``theta <- theta + alpha g`` (or one ``optimizer`` step on ``-g``).
            e. If ``exploration_noise``, add uniform noise in ``[-noise, noise]`` to each
               component of ``theta`` (the seed's MountainCar agents added ``[-1, 1]``).
            f. ``callback(batch, policy, lengths, terminated, rng)`` if given.

    Args:
        env: a gymnasium env, or a ``gymnasium.vector.VectorEnv`` whose ``num_envs`` divides
            ``batch_size`` (e.g. ``gym.make_vec("CartPole-v1", 100,
            vectorization_mode="vector_entry_point")``, far faster).
        policy: a policy with ``weighted_grad_log_prob`` and ``sample_batch``, trained in place.
        alpha: the step size of plain gradient ascent; ``None`` when ``optimizer`` is given.
        gamma: the discount rate in ``[0, 1]``.
        n_batches: the number of batches (updates).
        batch_size: episodes per batch (the seed: 100 linear, 200 neural).
        standardize: standardise the returns of each batch.
        discount_gradient: weight step t by ``gamma^t`` as the book's box does.
        reduction: ``"sum"`` or ``"mean"`` over the steps of the batch.
        optimizer: a :class:`sutton.nn.Optimizer` (e.g. ``RMSprop(lr=0.1)``) instead of ``alpha``.
        exploration_noise: half-width of the uniform noise added to ``theta`` after each batch.
        callback: called after each batch's update, e.g. to reset ``theta`` (the seed did on
            MountainCar); ``lengths`` and ``terminated`` describe the batch's episodes.
        seed: seeds the action choices, the noise and the env's first ``reset``.
        record_history: keep ``theta`` before every batch (``theta_history``).

    Returns:
        A :class:`PolicyGradientResult`; episodes are listed batch by batch (on a
        ``VectorEnv``, by sub-env within a round).

    Raises:
        TypeError: as :func:`reinforce`, or an ``optimizer`` that is not a :class:`sutton.nn.Optimizer`.
        ValueError: as :func:`reinforce`, or a bad ``reduction`` or ``batch_size``, or both of
            ``alpha`` and ``optimizer``.
        FloatingPointError: ``theta`` became infinite or NaN.

    Example:
        >>> env = gym.make_vec("CartPole-v1", num_envs=10, vectorization_mode="vector_entry_point")
        >>> policy = SoftmaxLinearPolicy(general_features(4, 2))
        >>> result = batch_reinforce(env, policy, 0.5, 0.99, n_batches=3, batch_size=10, seed=0)
        >>> result.episode_lengths.shape
        (30,)
    """
    vector = isinstance(env, gym.vector.VectorEnv)
    _check_env(env, policy, "batch_reinforce")
    if optimizer is None:
        alpha = _check_step_size(alpha, "alpha")
    elif alpha is not None:
        raise ValueError("give either alpha (plain gradient ascent) or optimizer (its lr is the step size), not both")
    elif not isinstance(optimizer, Optimizer):
        raise TypeError(f"optimizer must be a sutton.nn.Optimizer such as RMSprop(lr=0.1), got {optimizer!r}")
    gamma = _check_gamma(gamma)
    _check_positive_int(n_batches, "n_batches")
    _check_positive_int(batch_size, "batch_size")
    if vector and batch_size % env.num_envs:
        raise ValueError(f"batch_size ({batch_size}) must be a multiple of the VectorEnv's num_envs ({env.num_envs})")
    if reduction not in ("sum", "mean"):
        raise ValueError(f"reduction must be 'sum' or 'mean', got {reduction!r}")
    if not (np.isfinite(exploration_noise) and exploration_noise >= 0):
        raise ValueError(f"exploration_noise must be a finite number >= 0, got {exploration_noise}")
    rng = np.random.default_rng(seed)
    first_seed = int(rng.integers(2**31))
    theta = policy.theta
    returns, lengths, terminated = [], [], []
    history = [] if record_history else None
    for batch in range(n_batches):  # 1. Repeat for each batch
        if record_history:
            history.append(theta.copy())
        # a. Generate batch_size episodes with pi(.|., theta)
        reset_seed = first_seed if batch == 0 else None
        if vector:
            S, A, G, t_index, ep_returns, ep_lengths, ep_terminated = _vector_batch(env, policy, batch_size, gamma, rng, reset_seed)
        else:
            S, A, G, t_index, ep_returns, ep_lengths, ep_terminated = _serial_batch(env, policy, batch_size, gamma, rng, reset_seed)
        # b. Standardise the returns of the whole batch
        if standardize:
            G = G - G.mean()
            std = G.std()
            if std > 0:
                G = G / std
        # c. g = sum_t [gamma^t] G_t grad ln pi(A_t | S_t, theta)  (or the mean)
        weights = G * gamma ** t_index if discount_gradient else G
        g = policy.weighted_grad_log_prob(S, A, weights)
        if reduction == "mean":
            g = g / len(weights)
        # d. One step: theta <- theta + alpha g, or the optimizer's step on the loss -J
        if optimizer is None:
            theta += alpha * g
        else:
            optimizer.step([theta], [-g])
        # e. The seed's random exploration of theta
        if exploration_noise:
            theta += rng.uniform(-exploration_noise, exploration_noise, size=theta.shape)
        _check_finite(theta, "theta", (batch + 1) * batch_size, "the step size",
                      alpha if optimizer is None else optimizer.lr)
        returns.append(ep_returns)
        lengths.append(ep_lengths)
        terminated.append(ep_terminated)
        # f. The caller's hook (the seed's theta reset on MountainCar)
        if callback is not None:
            callback(batch, policy, ep_lengths, ep_terminated, rng)
    if record_history:
        history.append(theta.copy())
    return PolicyGradientResult(
        policy=policy, theta=theta.copy(), episode_returns=np.concatenate(returns),
        episode_lengths=np.concatenate(lengths), episode_terminated=np.concatenate(terminated),
        theta_history=np.array(history) if record_history else None,
    )


def _serial_batch(env, policy, batch_size, gamma, rng, reset_seed):
    """``batch_size`` episodes one after another: stacked states, actions, returns, step indices."""
    S, A, G, t_index = [], [], [], []
    ep_returns, ep_lengths, ep_terminated = np.zeros(batch_size), np.zeros(batch_size, np.intp), np.zeros(batch_size, bool)
    for i in range(batch_size):
        episode = generate_episode(env, policy, rng, seed=reset_seed if i == 0 else None)
        S.extend(episode.states)
        A.append(episode.actions)
        G.append(discounted_returns(episode.rewards, gamma))
        t_index.append(np.arange(len(episode)))
        ep_returns[i], ep_lengths[i], ep_terminated[i] = episode.rewards.sum(), len(episode), episode.terminated
    return (np.asarray(S), np.concatenate(A), np.concatenate(G), np.concatenate(t_index),
            ep_returns, ep_lengths, ep_terminated)


def _vector_batch(env, policy, batch_size, gamma, rng, reset_seed):
    """``batch_size`` episodes on a VectorEnv, one per sub-env per round, all sub-envs stepping together.

    Each round resets every sub-env, steps until each has finished one episode, and ignores
    what a sub-env does after its episode ended (its autoreset). Works with either autoreset mode.
    """
    n_envs = env.num_envs
    S, A, G, t_index = [], [], [], []
    ep_returns, ep_lengths, ep_terminated = [], [], []
    for round_index in range(batch_size // n_envs):
        obs, _ = env.reset(seed=reset_seed if round_index == 0 else None)
        active = np.ones(n_envs, dtype=bool)
        done_terminated = np.zeros(n_envs, dtype=bool)
        obs_steps, action_steps, reward_steps, mask_steps = [], [], [], []
        while active.any():
            actions = policy.sample_batch(obs, rng)
            next_obs, rewards, term, trunc, _ = env.step(actions)
            obs_steps.append(obs)
            action_steps.append(actions)
            reward_steps.append(np.where(active, rewards, 0.0))
            mask_steps.append(active.copy())
            done_terminated |= active & term
            active &= ~(term | trunc)
            obs = next_obs
        mask = np.array(mask_steps)  # (T, n_envs): step t belongs to sub-env i's episode
        R = np.array(reward_steps)
        # Returns by the backward recursion, for all sub-envs at once (rewards after the end are 0).
        Gr = np.empty_like(R)
        g = np.zeros(n_envs)
        for t in range(len(R) - 1, -1, -1):
            g = R[t] + gamma * g
            Gr[t] = g
        # Flatten sub-env by sub-env (episode order), keeping only the steps of each episode.
        order = mask.T
        S.append(np.array(obs_steps).swapaxes(0, 1)[order])
        A.append(np.array(action_steps).T[order])
        G.append(Gr.T[order])
        t_index.append(np.broadcast_to(np.arange(len(R)), order.shape)[order])
        ep_lengths.append(mask.sum(axis=0))
        ep_returns.append(R.sum(axis=0))
        ep_terminated.append(done_terminated)
    return (np.concatenate(S), np.concatenate(A), np.concatenate(G), np.concatenate(t_index),
            np.concatenate(ep_returns), np.concatenate(ep_lengths).astype(np.intp), np.concatenate(ep_terminated))


# ============================================================================ argument checks
def _check_positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _check_step_size(value: Any, name: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite step size, got {value}")
    return value


def _check_gamma(gamma: Any) -> float:
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a number in [0, 1], got {gamma!r}") from None
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    return gamma


def _check_finite(x: np.ndarray, name: str, episode: int, step_name: str, step: float) -> None:
    if not np.all(np.isfinite(x)):
        raise FloatingPointError(
            f"{name} became infinite or NaN by episode {episode}: the updates diverged; try a smaller {step_name} (now {step})"
        )


def _initial_parameters(values: Any, n: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros(n)
    array = np.array(values, dtype=float)  # a copy
    if array.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) to match the features, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has NaN or infinite entries")
    return array


def _check_env(env: Any, policy: Any, algorithm: str) -> None:
    """The env must have a Discrete action space matching the policy, and observations the features accept."""
    vector = isinstance(env, gym.vector.VectorEnv)
    if not isinstance(env, (gym.Env, gym.vector.VectorEnv)):
        raise TypeError(f"{algorithm} needs a gymnasium Env, got {type(env).__name__}")
    needed = ("theta", "sample", "grad_log_prob", "n_actions") + (("sample_batch", "weighted_grad_log_prob") if algorithm == "batch_reinforce" else ())
    missing = [name for name in needed if not hasattr(policy, name)]
    if missing:
        raise TypeError(f"{algorithm}: the policy lacks {', '.join(missing)} (use sutton.pg.SoftmaxLinearPolicy or SoftmaxMLPPolicy)")
    action_space = env.single_action_space if vector else env.action_space
    obs_space = env.single_observation_space if vector else env.observation_space
    if not isinstance(action_space, gym.spaces.Discrete):
        raise TypeError(f"{algorithm} needs a Discrete action space (softmax over actions), got {action_space}")
    if int(action_space.n) != policy.n_actions:
        raise ValueError(f"the env has {action_space.n} actions but the policy has {policy.n_actions}")
    features = getattr(policy, "features", None)
    obs_dim = getattr(policy, "obs_dim", None) if features is None else features.obs_dim
    n_states = None if features is None else features.n_states
    if obs_dim is not None:
        if not (isinstance(obs_space, gym.spaces.Box) and obs_space.shape == (obs_dim,)):
            raise TypeError(f"the policy expects observations of shape ({obs_dim},) (a Box), but the env has {obs_space}")
    if n_states is not None:
        if not isinstance(obs_space, gym.spaces.Discrete):
            raise TypeError(
                f"the policy's features take integer states, but the env observes {obs_space}; "
                "wrap Box spaces with sutton.wrappers.Discretize"
            )
        if int(obs_space.n) != n_states:
            raise ValueError(f"the features are for {n_states} states but the env has {obs_space.n}")


def _npz_path(path: str | Path) -> Path:
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")
