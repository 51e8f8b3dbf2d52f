"""EA-s genomes: admissible phases, both representations' operators, the sync spec format."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.exceptions import SyncSpecError
from evolution.sync import (
    BinaryCodec,
    BinarySync,
    RationalCodec,
    RationalSync,
    admissible_phases,
    crossover_binary,
    crossover_rational,
    decode_binary,
    encode_binary,
    format_sync_spec,
    mutate_binary,
    mutate_rational,
    parse_sync_spec,
    round_phase,
)

SEEDS = st.integers(0, 2**32 - 1)
ADMISSIBLE = set(admissible_phases(11))


def admissible(phase: Fraction, max_denominator: int = 11) -> bool:
    return 0 <= phase < 1 and phase.denominator <= max_denominator


def test_admissible_phases_are_the_reduced_fractions_below_twelve() -> None:
    phases = admissible_phases(11)
    assert len(phases) == 42 and phases[0] == 0 and phases[-1] == Fraction(10, 11)
    assert all(admissible(p) for p in phases)
    assert list(phases) == sorted(set(phases))
    assert admissible_phases(1) == (Fraction(0),)


def circular_distance(a: Fraction, b: Fraction) -> Fraction:
    d = abs(a - b) % 1
    return min(d, 1 - d)


@settings(max_examples=300, deadline=None)
@given(st.fractions(min_value=-2, max_value=3, max_denominator=10**6))
def test_rounding_picks_the_nearest_admissible_phase_on_the_circle(value: Fraction) -> None:
    rounded = round_phase(value, 11)
    assert rounded in ADMISSIBLE
    best = min(circular_distance(value, p) for p in ADMISSIBLE)
    assert circular_distance(value, rounded) == best


@settings(max_examples=200, deadline=None)
@given(SEEDS, st.integers(1, 20))
def test_rational_operators_keep_phases_admissible(seed: int, max_denominator: int) -> None:
    rng = np.random.default_rng(seed)
    codec = RationalCodec(max_denominator=max_denominator, crossover_p=1.0, mutation_p=1.0)
    a, b = codec.random(rng), codec.random(rng)
    before = (a, b)
    child = crossover_rational(rng, a, b, max_denominator)
    assert (a, b) == before
    mutated = mutate_rational(rng, child, max_denominator)
    bred = codec.breed(rng, a, b)
    for genome in (a, b, child, mutated, bred):
        assert len(genome.phases) == 4 and len(genome.reversed) == 4
        assert all(admissible(p, max_denominator) for p in genome.phases)
    for leg in range(4):  # each child phase comes from one of the five linear candidates
        p1, p2 = a.phases[leg], b.phases[leg]
        candidates = {
            round_phase(c, max_denominator)
            for c in (3 * p1 / 2 - p2 / 2, p1, (p1 + p2) / 2, p2, 3 * p2 / 2 - p1 / 2)
        }
        assert child.phases[leg] in candidates
        assert child.reversed[leg] in (a.reversed[leg], b.reversed[leg])


def test_rational_mutation_changes_exactly_one_gene_kind() -> None:
    rng = np.random.default_rng(3)
    genome = RationalSync((False,) * 4, (Fraction(0),) * 4)
    flips = redraws = 0
    for _ in range(400):
        child = mutate_rational(rng, genome, 11)
        changed_flags = sum(c != g for c, g in zip(child.reversed, genome.reversed, strict=True))
        changed_phases = sum(c != g for c, g in zip(child.phases, genome.phases, strict=True))
        assert changed_flags + changed_phases <= 1
        assert changed_flags <= 1
        flips += changed_flags
        redraws += changed_phases
    assert 150 < flips < 250 and redraws > 120


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="01", min_size=44, max_size=44))
def test_binary_genome_round_trips_through_its_decoded_values(bits: str) -> None:
    genome = BinarySync(bits)
    reversed_, phases = decode_binary(genome, 10)
    assert all(0 <= p < 1 and (p * 1024).is_integer() for p in phases)
    assert encode_binary(reversed_, phases, 10) == genome


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.booleans(), min_size=4, max_size=4),
    st.lists(st.integers(0, 1023), min_size=4, max_size=4),
)
def test_binary_layout_is_direction_bit_then_ten_phase_bits_per_leg(
    flags: list[bool], values: list[int]
) -> None:
    genome = encode_binary(tuple(flags), tuple(v / 1024 for v in values), 10)
    assert len(genome.bits) == 44
    for leg in range(4):
        chunk = genome.bits[leg * 11 : (leg + 1) * 11]
        assert chunk[0] == ("1" if flags[leg] else "0")
        assert int(chunk[1:], 2) == values[leg]
    assert decode_binary(genome, 10) == (tuple(flags), tuple(v / 1024 for v in values))


@settings(max_examples=200, deadline=None)
@given(SEEDS)
def test_binary_operators(seed: int) -> None:
    rng = np.random.default_rng(seed)
    codec = BinaryCodec()
    a, b = codec.random(rng), codec.random(rng)
    child = crossover_binary(rng, a, b)
    cut = next((i for i in range(44) if child.bits[i] != a.bits[i]), 44)
    assert child.bits[:cut] == a.bits[:cut] and child.bits[cut:] == b.bits[cut:]
    assert len(codec.breed(rng, a, b).bits) == 44


def test_bit_mutation_rate() -> None:
    rng = np.random.default_rng(4)
    genome = BinarySync("0" * 44)
    flipped = sum(mutate_binary(rng, genome, 0.005).bits.count("1") for _ in range(5000))
    expected = 5000 * 44 * 0.005
    assert abs(flipped - expected) < 5 * np.sqrt(expected)


def test_codecs_serialise_their_genomes() -> None:
    rng = np.random.default_rng(5)
    for codec in (RationalCodec(), BinaryCodec()):
        genome = codec.random(rng)
        assert codec.from_json(codec.to_json(genome)) == genome
    with pytest.raises(ValueError):
        RationalCodec().from_json({"reversed": [0, 0, 0, 0], "phases": [[1, 12]] * 4})
    assert RationalCodec().decode(RationalCodec().identity()) == ((False,) * 4, (0.0,) * 4)
    assert BinaryCodec().decode(BinaryCodec().identity()) == ((False,) * 4, (0.0,) * 4)


def test_sync_spec_parses_fractions_and_decimals() -> None:
    assert parse_sync_spec("+:0,+:1/2,-:1/4,-:3/4") == (
        (False, False, True, True),
        (0.0, 0.5, 0.25, 0.75),
    )
    assert parse_sync_spec(" +:0.5 , -:.25,+:1/3,-:0")[1] == (0.5, 0.25, 1 / 3, 0.0)


@pytest.mark.parametrize(
    ("text", "column", "message"),
    [
        ("+:0,+:1/2,-:1/4", 1, "expected 4 comma-separated"),
        ("+:0,+:0,+:0,+:0,+:0", 16, "expected 4 comma-separated"),
        ("+:0,*:1/2,-:1/4,-:3/4", 5, "direction must be + or -"),
        ("+:0,+1/2,-:1/4,-:3/4", 6, "expected ':'"),
        ("+:0,+:1/2,-:5/4,-:3/4", 13, "phase must be in [0, 1)"),
        ("+:0,+:1/0,-:1/4,-:3/4", 7, "zero denominator"),
        ("+:0,+:1/2,-:x,-:3/4", 13, "phase must be a fraction"),
        ("+:0,+:1/2,,-:3/4", 11, "empty item"),
        ("+:0,+:1/2,-:1/4,-:1", 19, "phase must be in [0, 1)"),
    ],
)
def test_malformed_sync_specs(text: str, column: int, message: str) -> None:
    with pytest.raises(SyncSpecError) as caught:
        parse_sync_spec(text)
    assert caught.value.column == column, str(caught.value)
    assert message in caught.value.reason


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.booleans(), min_size=4, max_size=4),
    st.lists(st.sampled_from(sorted(ADMISSIBLE)), min_size=4, max_size=4),
)
def test_sync_spec_round_trip(flags: list[bool], phases: list[Fraction]) -> None:
    values = tuple(float(p) for p in phases)
    text = format_sync_spec(flags, values)
    assert parse_sync_spec(text) == (tuple(flags), values)
    assert "." not in text  # admissible phases print as fractions
