"""Classic mistakes in the off-policy Monte Carlo exercises (``sutton.mc_off_policy``, §5.5-5.7)."""

import importlib
import inspect

from mutation import Mutant

PREDICTION = "test_prediction_is_the_importance_sampling_average_of_the_returns_it_played"
CONTROL = "test_control_weights_by_one_over_b_and_exits_at_the_first_non_greedy_action"


def _walk() -> tuple[str, str]:
    """The prediction walk's update block as it is in the reference, and with W updated first."""
    source = inspect.getsource(importlib.import_module("sutton.mc_off_policy").off_policy_mc_prediction)
    start = source.index("            # C(S_t, A_t) <- C(S_t, A_t) + W")
    end = source.index("\n", source.index("                break  # exit the walk"))
    block = source[start:end]
    update, tail = block.split("            # W <- W pi(A_t|S_t) / b(A_t|S_t)\n")
    return block, tail + "\n" + update.rstrip("\n")


_WALK, _WALK_W_FIRST = _walk()


def prediction(mistake, old, new, caught_by=PREDICTION, named_by=(), weighted=True):
    params = {"weighted": weighted} if caught_by == PREDICTION else {}
    return Mutant(chapter="mc_off_policy", mistake=mistake, function="off_policy_mc_prediction", old=old, new=new,
                  caught_by=caught_by, named_by=named_by, params=params)


def control(mistake, old, new, caught_by=CONTROL, named_by=()):
    return Mutant(chapter="mc_off_policy", mistake=mistake, function="off_policy_mc_control", old=old, new=new,
                  caught_by=caught_by, named_by=named_by)


MUTANTS = [
    # ---------------------------------------------------------------- §5.6 prediction
    prediction(
        "the ratio of the action being valued is included (W updated before the Q update)",
        old=_WALK, new=_WALK_W_FIRST, named_by=("action being valued",),
    ),
    prediction("forgetting gamma in G", old="G = gamma * G + rewards[t]", new="G = G + rewards[t]",
               named_by=("gamma",)),
    prediction("ordinary importance sampling exits the walk when W = 0", old="if weighted and W == 0.0:",
               new="if W == 0.0:", named_by=("W became 0", "weight 0"), weighted=False),
    prediction("ordinary importance sampling as Q += W / N (G - Q), not the mean of W G",
               old="Q[S][A] += (W * G - Q[S][A]) / N[S][A]", new="Q[S][A] += W / N[S][A] * (G - Q[S][A])",
               named_by=("(W G - Q) / N",), weighted=False),
    prediction("weighted importance sampling divides by N (the ordinary form)",
               old="Q[S][A] += W / C[S][A] * (G - Q[S][A])", new="Q[S][A] += (W * G - Q[S][A]) / N[S][A]",
               named_by=("W / C(S_t, A_t)",)),
    prediction("the ratio inverted: b / pi", old="ratio = (pi / np.where(b > 0, b, 1.0)).tolist()",
               new="ratio = (b / np.where(pi > 0, pi, 1.0)).tolist()", named_by=("importance_sampling", "pi/b")),
    prediction("C set to the latest W instead of summed", old="C[S][A] += W", new="C[S][A] = W",
               named_by=("C <- C + W", "summing the weights")),
    prediction("W not reset to 1 at the start of each episode", old="        W = 1.0\n",
               new="        W = W if env.episode_returns[:-1] else 1.0\n",
               named_by=("W is the product", "product of pi/b")),
    prediction("truncation treated as termination",
               old="G = 0.0 if terminated else sum(p * q for p, q in zip(pi_rows[S], Q[S]) if p > 0)",
               new="G = 0.0", caught_by="test_truncated_prediction_episodes_bootstrap_from_the_target_value",
               named_by=("truncat",)),
    prediction("bootstrap at termination",
               old="G = 0.0 if terminated else sum(p * q for p, q in zip(pi_rows[S], Q[S]) if p > 0)",
               new="G = sum(p * q for p, q in zip(pi_rows[S], Q[S]) if p > 0)",
               caught_by="test_truncated_prediction_episodes_bootstrap_from_the_target_value",
               named_by=("termination",)),
    prediction("the coverage of pi by b is not checked",
               old="env, Q, pi, b = _prediction_setup(env, rng, pi, b, gamma, n_episodes, Q_init, max_episode_steps)",
               new="b_given = b\n    env, Q, pi, b = _prediction_setup(env, rng, pi, pi, gamma, n_episodes, Q_init, "
                   "max_episode_steps)\n    b = validate_policy(b_given, env.n_states, env.n_actions)",
               caught_by="test_a_behaviour_policy_that_does_not_cover_pi_is_refused", named_by=("cover",)),
    prediction("weighted importance sampling never exits the walk when W = 0 and counts zero-weight returns",
               old="if weighted and W == 0.0:", new="if False:",
               caught_by="test_weighted_prediction_stops_the_walk_when_w_becomes_zero", named_by=("exit",)),
    # ---------------------------------------------------------------- §5.7 control
    control("no exit when A_t is not the greedy action", old="            if A != pi[S]:\n                break\n",
            new="", named_by=("no exit",)),
    control("W multiplied by b instead of divided", old="W /= b_probs[t]", new="W *= b_probs[t]",
            named_by=("multiplied by b",)),
    control("pi(S_t) not updated inside the walk", old="            pi[S] = Q[S].index(max(Q[S]))\n", new="",
            named_by=("not updated",)),
    control("the step size is 1 / C without W", old="Q[S][A] += W / C[S][A] * (G - Q[S][A])",
            new="Q[S][A] += (G - Q[S][A]) / C[S][A]", named_by=("1 / C",)),
    control("b's probability of the action taken is always the greedy action's",
            old="b_probs.append(epsilon / n_available[S] + (1.0 - epsilon if A == pi[S] else 0.0))",
            new="b_probs.append(1.0 - epsilon + epsilon / env.n_actions)", named_by=("greedy action's probability",)),
    control("forgetting gamma in G", old="G = gamma * G + rewards[t]", new="G = G + rewards[t]", named_by=("gamma",)),
    control("W not reset to 1 at the start of each episode", old="        W = 1.0\n",
            new="        W = W if env.episode_returns[:-1] else 1.0\n", named_by=("not reset",)),
    control("a greedy behaviour policy (not soft)", old="A = soft(pi[S], epsilon, available[S])",
            new="A = soft(pi[S], 0.0, available[S])",
            caught_by="test_control_behaviour_policy_is_soft_and_explores_with_epsilon", named_by=("soft",)),
    control("truncation treated as termination", old="G = 0.0 if terminated else max(Q[S])", new="G = 0.0",
            caught_by="test_control_truncated_episodes_bootstrap_and_terminated_ones_do_not",
            named_by=("truncat",)),
    control("bootstrap at termination", old="G = 0.0 if terminated else max(Q[S])", new="G = max(Q[S])",
            caught_by="test_control_truncated_episodes_bootstrap_and_terminated_ones_do_not",
            named_by=("termination",)),
]
