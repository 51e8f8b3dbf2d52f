"""Tournament selection: the best of k wins at the expected rate; bloat control on size."""

from __future__ import annotations

import numpy as np

from evolution.selection import ranks, select_proportional_tournament, select_tournament

N, DRAWS = 50, 200_000


def expected_share(rank: int, k: int, n: int = N) -> float:
    """P(the rank-th best wins a k-tournament drawn with replacement from n)."""
    return ((n - rank) / n) ** k - ((n - rank - 1) / n) ** k


def shares(winners: np.ndarray, n: int = N) -> np.ndarray:
    return np.bincount(winners, minlength=n) / len(winners)


def tolerance(p: float) -> float:
    return 4.5 * np.sqrt(p * (1 - p) / DRAWS)


def test_tournament_of_seven_picks_the_best_at_the_expected_rate() -> None:
    rng = np.random.default_rng(0)
    fitness = rng.permutation(N).astype(float)  # distinct; fitness == rank
    observed = shares(select_tournament(rng, fitness, 7, DRAWS))
    order = np.argsort(fitness)
    for rank in (0, 1, 2, 10):
        p = expected_share(rank, 7)
        assert abs(observed[order[rank]] - p) < tolerance(p), (rank, observed[order[rank]], p)
    # without replacement the best would win 7/50 = 0.14 of the time, 0.131944 with
    assert abs(observed[order[0]] - 7 / 50) > tolerance(7 / 50)


def test_tournament_of_three_for_sync() -> None:
    rng = np.random.default_rng(1)
    fitness = rng.permutation(N).astype(float)
    observed = shares(select_tournament(rng, fitness, 3, DRAWS))
    best = int(np.argmin(fitness))
    assert abs(observed[best] - expected_share(0, 3)) < tolerance(expected_share(0, 3))
    assert observed[int(np.argmax(fitness))] < 1e-3  # the worst wins only 3 copies of itself


def test_proportional_tournament_decides_r_of_them_on_fitness() -> None:
    rng = np.random.default_rng(2)
    fitness = rng.permutation(N).astype(float)
    sizes = (N - fitness).astype(int) * 3  # the fittest is the biggest
    best = int(np.argmin(fitness))
    for r in (1.0, 0.5, 0.0):
        observed = shares(select_proportional_tournament(rng, fitness, sizes, 7, r, DRAWS))
        p_fit = r * expected_share(0, 7)  # the fittest only wins tournaments on fitness
        assert abs(observed[best] - p_fit) < tolerance(p_fit) + 1e-4
        smallest = int(np.argmax(fitness))
        p_size = (1 - r) * expected_share(0, 7)
        assert abs(observed[smallest] - p_size) < tolerance(p_size) + 1e-4


def test_ranks_break_ties_by_the_next_key_then_by_index() -> None:
    assert ranks([2.0, 1.0, 1.0, 3.0]).tolist() == [2, 0, 1, 3]
    assert ranks([1.0, 1.0, 1.0], [5, 3, 3]).tolist() == [2, 0, 1]
    assert ranks([1, 0, 1], [0.5, 9.0, 0.1]).tolist() == [2, 0, 1]


def test_same_generator_same_selection() -> None:
    fitness = np.arange(30.0)
    a = select_tournament(np.random.default_rng(9), fitness, 7, 100)
    b = select_tournament(np.random.default_rng(9), fitness, 7, 100)
    assert a.tolist() == b.tolist()
