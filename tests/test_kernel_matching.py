"""The kernel's pairing of a crowded cell: the blossom matching against trying every pairing.

``brute_force`` below is the kernel's former matching, kept here as the oracle: it enumerates
all (n - 1)!! perfect matchings, so for n up to 10 (945 matchings) it is exact and cheap. The
blossom matching must agree on the least cost, on whether any allowed matching exists, and on
the ``ambiguous`` flag (second-best cost below 3 x best + 1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest

from ctcr import kernel


def brute_force(cost):
    """(pairs, ambiguous) by trying every pairing (the kernel's matching before the blossom)."""
    idx = list(range(len(cost)))
    best, second = None, None

    def rec(rest, acc, c_acc):
        nonlocal best, second
        if not rest:
            if best is None or c_acc < best[0]:
                second = best
                best = (c_acc, list(acc))
            elif second is None or c_acc < second[0]:
                second = (c_acc, list(acc))
            return
        i = rest[0]
        for j in rest[1:]:
            if np.isfinite(cost[i][j]):
                rec([r for r in rest if r not in (i, j)], acc + [(i, j)], c_acc + cost[i][j])

    rec(idx, [], 0.0)
    if best is None:
        return None, True, None, None
    ambiguous = second is not None and second[0] < 3.0 * best[0] + 1e-12
    return best[1], ambiguous, best[0], None if second is None else second[0]


def pair_cost(cost, pairs):
    return sum(cost[i][j] for i, j in pairs)


def random_cost(rng, n, p_inf, spread):
    """A symmetric random cost, a fraction ``p_inf`` of its pairs forbidden (infinite).

    ``spread`` > 1 draws costs on a log scale so that one matching often stands out (flag
    false) as well as near ties (flag true).
    """
    if spread > 1:
        c = 10.0 ** rng.uniform(-3, np.log10(spread), (n, n))
    else:
        c = rng.uniform(0, 1, (n, n))
    c = np.triu(c, 1)
    c[np.triu(rng.uniform(size=(n, n)) < p_inf, 1)] = np.inf
    c = c + c.T
    np.fill_diagonal(c, np.inf)
    return c


def check_one(cost):
    pairs, amb = kernel.best_matching(cost)
    bf_pairs, bf_amb, bf_best, bf_second = brute_force(cost)
    if bf_pairs is None:
        assert pairs is None and amb
        return "none"
    assert pairs is not None
    # A perfect matching: every point once, only allowed pairs.
    assert sorted(p for pair in pairs for p in pair) == list(range(len(cost)))
    assert all(np.isfinite(cost[i][j]) for i, j in pairs)
    # Summed costs of a handful of pairs: equal to rounding (relative 1e-12).
    assert pair_cost(cost, pairs) == pytest.approx(bf_best, rel=1e-12, abs=1e-15)
    # The flag: the blossom's second-best is the exact second-best too, so the flags agree
    # except where the second-best sits within rounding of 3 x best + 1e-12 (not drawn here:
    # such a draw is told apart and skipped by the margin test below).
    if bf_second is not None and abs(bf_second - (3.0 * bf_best + 1e-12)) < 1e-9 * (1 + bf_second):
        return "edge"
    assert amb == bf_amb
    return "amb" if amb else "clear"


@pytest.mark.parametrize("n", [2, 4, 6, 8, 10])
def test_blossom_matches_brute_force(n):
    rng = np.random.default_rng(20261221 + n)
    kinds = {}
    draws = 60 if n <= 8 else 12
    for k in range(draws):
        p_inf = (0.0, 0.3, 0.6)[k % 3]
        spread = (1.0, 1e4)[(k // 3) % 2]
        kind = check_one(random_cost(rng, n, p_inf, spread))
        kinds[kind] = kinds.get(kind, 0) + 1
    # The draws exercise both flags (n >= 4) and, with forbidden pairs, no matching at all.
    if n >= 4:
        assert kinds.get("amb", 0) > 0 and kinds.get("clear", 0) > 0, kinds
    if n >= 6:
        assert kinds.get("none", 0) > 0, kinds


def test_forbidden_pairs_force_the_only_matching():
    """Only one perfect matching is allowed: it is returned and is not ambiguous."""
    n = 8
    cost = np.full((n, n), np.inf)
    for i in range(0, n, 2):  # pairs (0,1), (2,3), ... dear, but the only ones allowed
        cost[i, i + 1] = cost[i + 1, i] = 100.0
    pairs, amb = kernel.best_matching(cost)
    assert sorted(pairs) == [(0, 1), (2, 3), (4, 5), (6, 7)]
    assert not amb


def test_equal_costs_are_ambiguous():
    """Four points at one omega: every pairing costs 0, so the cell is ambiguous."""
    pairs, amb = kernel.best_matching(np.zeros((4, 4)))
    assert pairs is not None and amb


def test_crowded_cell_beyond_brute_force():
    """A 40-point cell (39!! ~ 3e23 pairings): points on 20 branches at distinct omega, two each.

    The pairing by continuity of omega joins each branch's two points (cost 2e-3 each, against
    >= 1 for any cross pairing), which the blossom finds at once, and the flag is clear.
    """
    rng = np.random.default_rng(7)
    w = np.repeat(np.arange(20.0), 2) + np.tile([0.0, 1e-3], 20)
    perm = rng.permutation(40)
    w = w[perm]
    cost = np.abs(w[:, None] - w[None, :])
    np.fill_diagonal(cost, np.inf)
    pairs, amb = kernel.best_matching(cost)
    assert all(abs(w[i] - w[j]) < 2e-3 for i, j in pairs)
    assert len(pairs) == 20 and not amb
