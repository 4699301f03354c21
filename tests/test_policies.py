"""Policies (``sutton.policies``): the one epsilon-greedy tie rule, checked by its frequencies.

The rule (stated in the module docstring): with probability epsilon an available action
uniformly at random, otherwise one of the greedy actions uniformly at random;
``epsilon_greedy_policy`` is that distribution. The exact reference is the formula
``epsilon / |A(s)| + (1 - epsilon) / k`` for each of the ``k`` tied greedy actions, written
out here by hand; the sampled frequencies of both action choosers must match it.

Statistical tolerance: over ``n`` draws the frequency of an action of probability ``p`` has
standard error ``sqrt(p (1 - p) / n)``; each frequency must lie within ``Z = 5`` standard
errors (a correct chooser fails one comparison with probability 5.7e-7, so all of a run's at
most 5 actions x 60 examples x 2 choosers together with probability below 4e-4), and an
action of probability 0 must never be drawn. The hypothesis CI profile is derandomised.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sutton.policies import (
    EpsilonGreedy,
    epsilon_greedy_action,
    epsilon_greedy_policy,
    greedy_policy,
)

Z = 5.0
N_DRAWS = 4000


def by_hand(q: list[float], epsilon: float, mask: list[bool]) -> np.ndarray:
    """The epsilon-greedy distribution of one row, from the rule's words (not from the code under test)."""
    available = [a for a in range(len(q)) if mask[a]]
    best = max(q[a] for a in available)
    ties = [a for a in available if q[a] == best]
    p = np.zeros(len(q))
    for a in available:
        p[a] += epsilon / len(available)
    for a in ties:
        p[a] += (1.0 - epsilon) / len(ties)
    return p


@st.composite
def rows(draw):
    """A row of Q with many ties (values from {0, 1, 2}), a mask with at least one action, and epsilon."""
    n = draw(st.integers(1, 5))
    q = draw(st.lists(st.sampled_from([0.0, 1.0, 2.0]), min_size=n, max_size=n))
    mask = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    mask[draw(st.integers(0, n - 1))] = True
    epsilon = draw(st.sampled_from([0.0, 0.1, 0.5, 1.0]))
    return q, mask, epsilon


def assert_frequencies_match(counts: np.ndarray, p: np.ndarray) -> None:
    n = counts.sum()
    freq = counts / n
    se = np.sqrt(p * (1 - p) / n)
    assert np.all(counts[p == 0] == 0), (counts, p)
    assert np.all(np.abs(freq - p) <= Z * se + 1e-12), (freq, p)


@settings(max_examples=60)
@given(rows(), st.booleans(), st.integers(0, 2**32 - 1))
def test_epsilon_greedy_policy_is_the_rule(row, use_mask, seed):
    """The array form gives each action exactly the rule's probability (ties share the greedy mass)."""
    q, mask, epsilon = row
    mask = mask if use_mask else [True] * len(q)
    pi = epsilon_greedy_policy(np.array([q]), epsilon, np.array([mask]) if use_mask else None)
    np.testing.assert_allclose(pi[0], by_hand(q, epsilon, mask), rtol=0, atol=1e-15)
    assert pi[0].sum() == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=60)
@given(rows(), st.booleans(), st.integers(0, 2**32 - 1))
def test_epsilon_greedy_action_frequencies_match_the_policy(row, use_mask, seed):
    """epsilon_greedy_action draws each action as often as epsilon_greedy_policy says (ties included)."""
    q, mask, epsilon = row
    mask = mask if use_mask else [True] * len(q)
    p = epsilon_greedy_policy(np.array([q]), epsilon, np.array([mask]))[0]
    rng = np.random.default_rng(seed)
    row_mask = np.array(mask) if use_mask else None
    draws = [epsilon_greedy_action(np.array(q), epsilon, rng, row_mask) for _ in range(N_DRAWS)]
    assert_frequencies_match(np.bincount(draws, minlength=len(q)), p)


@settings(max_examples=60)
@given(rows(), st.booleans(), st.integers(0, 2**32 - 1))
def test_the_fast_epsilon_greedy_frequencies_match_the_policy(row, use_mask, seed):
    """EpsilonGreedy.choose (the TD loops' chooser) follows the same rule, with or without a list of
    available actions (the TD loops keep Q = -inf for the missing ones)."""
    q, mask, epsilon = row
    mask = mask if use_mask else [True] * len(q)
    p = epsilon_greedy_policy(np.array([q]), epsilon, np.array([mask]))[0]
    choose = EpsilonGreedy(len(q), np.random.default_rng(seed)).choose
    values = [v if m else -np.inf for v, m in zip(q, mask)]
    available = [a for a in range(len(q)) if mask[a]] if use_mask else None
    draws = [choose(values, epsilon, available) for _ in range(N_DRAWS)]
    assert_frequencies_match(np.bincount(draws, minlength=len(q)), p)


@settings(max_examples=30)
@given(rows(), st.booleans(), st.integers(0, 2**32 - 1))
def test_epsilon_soft_around_an_action_is_choose_with_that_action_the_only_greedy_one(row, use_mask, seed):
    """EpsilonGreedy.soft(a, epsilon) (off-policy control's behaviour: the target's action made epsilon-soft)
    draws the same actions, from the same random numbers, as choose on values whose unique greedy action is a."""
    q, mask, epsilon = row
    mask = mask if use_mask else [True] * len(q)
    available = [a for a in range(len(q)) if mask[a]] if use_mask else None
    action = (available or list(range(len(q))))[-1]
    values = [1.0 if a == action else (0.0 if m else -np.inf) for a, m in enumerate(mask)]
    soft = EpsilonGreedy(len(q), np.random.default_rng(seed)).soft
    choose = EpsilonGreedy(len(q), np.random.default_rng(seed)).choose
    assert [soft(action, epsilon, available) for _ in range(500)] == [
        choose(values, epsilon, available) for _ in range(500)]


def test_ties_by_hand():
    """Two of three actions tied for the best, epsilon = 0.3: 0.1 + 0.35 each for them, 0.1 for the third;
    the deterministic greedy policy takes the lowest tied index."""
    Q = np.array([[1.0, 2.0, 2.0]])
    np.testing.assert_allclose(epsilon_greedy_policy(Q, 0.3), [[0.1, 0.45, 0.45]], atol=1e-15)
    np.testing.assert_array_equal(greedy_policy(Q), [[0.0, 1.0, 0.0]])
    mask = np.array([[True, False, True]])  # action 1 is missing: action 2 is the only greedy one
    np.testing.assert_allclose(epsilon_greedy_policy(Q, 0.3, mask), [[0.15, 0.0, 0.85]], atol=1e-15)
