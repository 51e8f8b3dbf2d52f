"""Statistics over seeds, checked against values computed by hand."""

from __future__ import annotations

import math

import pytest

from gaitlab.app.reproduction.stats import (
    RankTest,
    cliffs_delta,
    finite,
    kruskal_test,
    median,
    min_significant_delta,
    rank_test,
    spread,
)


def test_spread_of_four_values() -> None:
    s = spread([1.0, 2.0, 3.0, 4.0])
    assert s is not None
    assert (s.n, s.mean, s.median, s.minimum, s.maximum) == (4, 2.5, 2.5, 1.0, 4.0)
    assert s.sd == pytest.approx(math.sqrt(5 / 3))  # sample sd: sum of squares 5, n - 1 = 3
    # Quartiles by linear interpolation: positions 0.75 and 2.25 of the sorted values.
    assert (s.q1, s.q3) == (pytest.approx(1.75), pytest.approx(3.25))
    assert s.to_dict()["min"] == 1.0


def test_spread_drops_unmeasured_values_and_one_seed_has_no_sd() -> None:
    s = spread([None, 2.0, math.nan, math.inf])
    assert s is not None and s.n == 1 and s.sd is None and s.q1 == s.q3 == 2.0
    assert spread([]) is None and spread([None]) is None
    assert finite([1, None, float("nan"), 2.5]) == [1.0, 2.5]
    assert median([3.0, None, 1.0, 2.0]) == 2.0 and median([None]) is None


def test_cliffs_delta_counts_pairs() -> None:
    # (1,2) (1,4) (2,4) (3,4) below, (3,2) above, (2,2) a tie: (1 - 4) / 6.
    assert cliffs_delta([1, 2, 3], [2, 4]) == pytest.approx(-0.5)
    assert cliffs_delta([5, 6], [1, 2]) == 1.0
    with pytest.raises(ValueError):
        cliffs_delta([], [1.0])


def test_rank_test_exact_without_ties() -> None:
    # Every a below every b: U = 0; of the C(6, 3) = 20 equally likely splits one has U = 0.
    less = rank_test([1, 2, 3], [4, 5, 6], "less")
    assert less is not None
    assert less.u == 0 and less.p == pytest.approx(1 / 20) and less.delta == -1.0
    two = rank_test([1, 2, 3], [4, 5, 6])
    assert two is not None and two.p == pytest.approx(2 / 20)
    greater = rank_test([1, 2, 3], [4, 5, 6], "greater")
    assert greater is not None and greater.p == pytest.approx(1.0)
    # U = 2 (5 above 3 and 4). U of two samples of 3 takes 0..9 with counts
    # 1, 1, 2, 3, 3, 3, 3, 2, 1, 1 (of 20): P(U <= 2) = 4 / 20.
    mixed = rank_test([1, 2, 5], [3, 4, 6], "less")
    assert mixed is not None
    assert mixed.u == 2 and mixed.p == pytest.approx(0.2)
    assert mixed.delta == pytest.approx(2 * 2 / 9 - 1)
    assert mixed.delta == pytest.approx(cliffs_delta([1, 2, 5], [3, 4, 6]))
    # Five against six, all below: one split in C(11, 5) = 462.
    five = rank_test([1, 2, 3, 4, 5], [6, 7, 8, 9, 10, 11], "less")
    assert five is not None and five.p == pytest.approx(1 / 462)


def test_rank_test_with_ties_uses_the_normal_approximation() -> None:
    # a = 1, 2, 2 and b = 2, 3, 4: U_a = 0.5 + 0.5 = 1. Ranks 1, 3, 3, 3, 5, 6 (one tie of
    # three): var = n1 n2 / 12 * ((N + 1) - (t^3 - t) / (N (N - 1))) = 0.75 * (7 - 24 / 30).
    # Two-sided with the continuity correction: z = (max(U, 9 - U) - 4.5 - 0.5) / sqrt(var).
    test = rank_test([1, 2, 2], [2, 3, 4])
    assert test is not None and test.u == 1
    z = (8 - 4.5 - 0.5) / math.sqrt(0.75 * (7 - 24 / 30))
    assert test.p == pytest.approx(math.erfc(z / math.sqrt(2)))
    assert test.delta == pytest.approx(cliffs_delta([1, 2, 2], [2, 3, 4]))


def test_rank_test_needs_values_in_both_samples() -> None:
    assert rank_test([], [1.0]) is None
    assert rank_test([None, math.nan], [1.0, 2.0]) is None
    one = rank_test([1.0], [2.0])
    assert one is not None and one.n_a == one.n_b == 1


def test_rank_test_round_trips() -> None:
    test = rank_test([1, 2, 3], [4, 5, 6], "less")
    assert test is not None and RankTest.from_dict(test.to_dict()) == test


def test_kruskal_by_hand() -> None:
    # Rank sums 6, 15, 24 of N = 9: H = 12 / (9 * 10) * (36 + 225 + 576) / 3 - 3 * 10 = 7.2,
    # and the chi-square survival function with 2 degrees of freedom is exp(-H / 2).
    test = kruskal_test([[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    assert test is not None
    assert test.h == pytest.approx(7.2) and test.p == pytest.approx(math.exp(-3.6))
    assert test.sizes == (3, 3, 3)
    assert kruskal_test([[1, 2]]) is None
    assert kruskal_test([[1, 2], []]) is None
    assert kruskal_test([[1, 1], [1, 1]]) is None  # all equal: H undefined


def _exact_tail(n_a: int, n_b: int, u: int) -> float:
    """P(U <= u) under the null, counted over every way to rank n_a among n_a + n_b."""
    from itertools import combinations

    total = hits = 0
    for picks in combinations(range(n_a + n_b), n_a):  # a's ranks, 0 the lowest
        stat = sum(rank - i for i, rank in enumerate(picks))  # b values below each a
        total += 1
        hits += stat <= u
    return hits / total


@pytest.mark.parametrize(("n_a", "n_b"), [(4, 4), (5, 5), (4, 6), (6, 6)])
def test_min_significant_delta_is_the_exact_one_sided_threshold(n_a: int, n_b: int) -> None:
    # The largest U whose exact tail stays below 0.05 sets the smallest |delta|.
    u = max(k for k in range(n_a * n_b + 1) if _exact_tail(n_a, n_b, k) < 0.05)
    expected = 1.0 - 2.0 * u / (n_a * n_b)
    assert min_significant_delta(n_a, n_b, "less") == pytest.approx(expected)
    assert min_significant_delta(n_a, n_b, "greater") == pytest.approx(expected)


def test_min_significant_delta_of_five_and_ten_seeds() -> None:
    assert min_significant_delta(5, 5) == pytest.approx(0.68)  # U <= 4 of 25 (p = 12/252)
    assert min_significant_delta(5, 5, "two-sided") == pytest.approx(0.84)
    ten = min_significant_delta(10, 10)
    assert ten is not None and ten < 0.474  # there the effect-size rule can decide
    assert min_significant_delta(3, 3) is None  # p = 1/20 at best: never below 0.05
    assert min_significant_delta(1, 5) is None
