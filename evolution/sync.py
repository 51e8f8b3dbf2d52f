"""EA-s genomes: per-leg direction and phase shift, rational or binary coded (thesis 5.2)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from body.legs import LEGS
from evolution.exceptions import SyncSpecError

__all__ = [
    "BinaryCodec",
    "BinarySync",
    "RationalCodec",
    "RationalSync",
    "SyncCodec",
    "SyncGenome",
    "admissible_phases",
    "crossover_binary",
    "crossover_rational",
    "decode_binary",
    "encode_binary",
    "format_sync_spec",
    "make_codec",
    "mutate_binary",
    "mutate_rational",
    "parse_sync_item",
    "parse_sync_spec",
    "round_phase",
]


Decoded = tuple[tuple[bool, ...], tuple[float, ...]]


@dataclass(frozen=True)
class RationalSync:
    """4 direction flags (True = reversed) and 4 reduced fractions in [0, 1) (thesis 5.2.1.1)."""

    reversed: tuple[bool, ...]
    phases: tuple[Fraction, ...]


@dataclass(frozen=True)
class BinarySync:
    """Per leg one direction bit then the phase bits, MSB first (thesis 5.2.1.2)."""

    bits: str


SyncGenome = RationalSync | BinarySync


@lru_cache(maxsize=64)
def admissible_phases(max_denominator: int) -> tuple[Fraction, ...]:
    """All p/q in [0, 1) with q <= max_denominator, reduced, ascending (42 values for 11)."""
    values = {Fraction(p, q) for q in range(1, max_denominator + 1) for p in range(q)}
    return tuple(sorted(values))


def round_phase(value: Fraction, max_denominator: int) -> Fraction:
    """The admissible phase nearest to `value` on the phase circle.

    The phase is periodic (a shift of 1.3 is the gait of 0.3), so out-of-range values from
    the linear crossover wrap rather than clamp; 1 is the same point as 0.
    """
    nearest = (value % 1).limit_denominator(max_denominator)
    return Fraction(0) if nearest == 1 else nearest


def crossover_rational(
    rng: np.random.Generator, a: RationalSync, b: RationalSync, max_denominator: int
) -> RationalSync:
    """Uniform on the flags; modified linear on the phases (thesis 5.2.4.1, Wright 1991)."""
    take_a = rng.random(LEGS) < 0.5
    picks = rng.integers(0, 5, size=LEGS)
    flags = tuple(
        bool(x if t else y) for x, y, t in zip(a.reversed, b.reversed, take_a, strict=True)
    )
    phases: list[Fraction] = []
    for p1, p2, pick in zip(a.phases, b.phases, picks, strict=True):
        choices = (
            Fraction(3, 2) * p1 - Fraction(1, 2) * p2,
            p1,
            (p1 + p2) / 2,
            p2,
            Fraction(3, 2) * p2 - Fraction(1, 2) * p1,
        )
        phases.append(round_phase(choices[int(pick)], max_denominator))
    return RationalSync(flags, tuple(phases))


def mutate_rational(
    rng: np.random.Generator, genome: RationalSync, max_denominator: int
) -> RationalSync:
    """Flip one flag or redraw one phase, the gene chosen uniformly of 8 (thesis 5.2.5.1)."""
    gene = int(rng.integers(0, 2 * LEGS))
    flags = list(genome.reversed)
    phases = list(genome.phases)
    if gene < LEGS:
        flags[gene] = not flags[gene]
    else:
        choices = admissible_phases(max_denominator)
        phases[gene - LEGS] = choices[int(rng.integers(0, len(choices)))]
    return RationalSync(tuple(flags), tuple(phases))


def crossover_binary(rng: np.random.Generator, a: BinarySync, b: BinarySync) -> BinarySync:
    """Single point: head of `a`, tail of `b`, cut strictly inside (thesis 5.2.4.2)."""
    cut = int(rng.integers(1, len(a.bits)))
    return BinarySync(a.bits[:cut] + b.bits[cut:])


def mutate_binary(rng: np.random.Generator, genome: BinarySync, p: float) -> BinarySync:
    """Each bit flips independently with probability p (thesis 5.2.5.2: 0.005)."""
    flips = rng.random(len(genome.bits)) < p
    if not flips.any():
        return genome
    return BinarySync(
        "".join(
            ("1" if c == "0" else "0") if f else c for c, f in zip(genome.bits, flips, strict=True)
        )
    )


def encode_binary(
    reversed_: tuple[bool, ...], phases: tuple[float, ...], phase_bits: int
) -> BinarySync:
    """The bit string of 4 legs; each phase must be a multiple of 1/2**phase_bits in [0, 1)."""
    scale = 1 << phase_bits
    bits: list[str] = []
    for flag, phase in zip(reversed_, phases, strict=True):
        value = Fraction(phase) * scale
        if value.denominator != 1 or not 0 <= value < scale:
            raise ValueError(f"phase {phase!r} is not k/{scale} in [0, 1)")
        bits.append(("1" if flag else "0") + format(int(value), f"0{phase_bits}b"))
    return BinarySync("".join(bits))


def decode_binary(genome: BinarySync, phase_bits: int) -> Decoded:
    width = 1 + phase_bits
    if len(genome.bits) != LEGS * width:
        raise ValueError(f"a binary sync genome has {LEGS * width} bits, not {len(genome.bits)}")
    chunks = [genome.bits[i * width : (i + 1) * width] for i in range(LEGS)]
    return (
        tuple(c[0] == "1" for c in chunks),
        tuple(int(c[1:], 2) / (1 << phase_bits) for c in chunks),
    )


class SyncCodec(Protocol):
    """The interface both representations implement (thesis 5.2: 'the same interface')."""

    representation: str

    def random(self, rng: np.random.Generator) -> SyncGenome: ...
    def identity(self) -> SyncGenome: ...
    def breed(self, rng: np.random.Generator, a: SyncGenome, b: SyncGenome) -> SyncGenome: ...
    def decode(self, genome: SyncGenome) -> Decoded: ...
    def to_json(self, genome: SyncGenome) -> Any: ...
    def from_json(self, data: Any) -> SyncGenome: ...


@dataclass(frozen=True)
class RationalCodec:
    max_denominator: int = 11
    crossover_p: float = 0.9
    mutation_p: float = 0.1
    representation: str = "rational"

    def random(self, rng: np.random.Generator) -> RationalSync:
        # Uniform over the admissible fractions, not over [0, 1) then rounded: rounding
        # would favour fractions with wide gaps around them (0, 1/2).
        choices = admissible_phases(self.max_denominator)
        flags = rng.random(LEGS) < 0.5
        picks = rng.integers(0, len(choices), size=LEGS)
        return RationalSync(tuple(bool(f) for f in flags), tuple(choices[int(i)] for i in picks))

    def identity(self) -> RationalSync:
        return RationalSync((False,) * LEGS, (Fraction(0),) * LEGS)

    def breed(self, rng: np.random.Generator, a: SyncGenome, b: SyncGenome) -> RationalSync:
        assert isinstance(a, RationalSync) and isinstance(b, RationalSync)
        child = (
            crossover_rational(rng, a, b, self.max_denominator)
            if rng.random() < self.crossover_p
            else a
        )
        if rng.random() < self.mutation_p:
            child = mutate_rational(rng, child, self.max_denominator)
        return child

    def decode(self, genome: SyncGenome) -> Decoded:
        assert isinstance(genome, RationalSync)
        return genome.reversed, tuple(float(p) for p in genome.phases)

    def to_json(self, genome: SyncGenome) -> Any:
        assert isinstance(genome, RationalSync)
        return {
            "reversed": list(genome.reversed),
            "phases": [[p.numerator, p.denominator] for p in genome.phases],
        }

    def from_json(self, data: Any) -> RationalSync:
        phases = tuple(Fraction(int(p), int(q)) for p, q in data["phases"])
        if len(phases) != LEGS or any(
            not 0 <= p < 1 or p.denominator > self.max_denominator for p in phases
        ):
            raise ValueError(f"inadmissible rational phases {data['phases']!r}")
        return RationalSync(tuple(bool(r) for r in data["reversed"]), phases)


@dataclass(frozen=True)
class BinaryCodec:
    phase_bits: int = 10
    crossover_p: float = 0.9
    bit_mutation_p: float = 0.005
    representation: str = "binary"

    def random(self, rng: np.random.Generator) -> BinarySync:
        draws = rng.random(LEGS * (1 + self.phase_bits)) < 0.5
        return BinarySync("".join("1" if d else "0" for d in draws))

    def identity(self) -> BinarySync:
        return BinarySync("0" * LEGS * (1 + self.phase_bits))

    def breed(self, rng: np.random.Generator, a: SyncGenome, b: SyncGenome) -> BinarySync:
        assert isinstance(a, BinarySync) and isinstance(b, BinarySync)
        child = crossover_binary(rng, a, b) if rng.random() < self.crossover_p else a
        return mutate_binary(rng, child, self.bit_mutation_p)

    def decode(self, genome: SyncGenome) -> Decoded:
        assert isinstance(genome, BinarySync)
        return decode_binary(genome, self.phase_bits)

    def to_json(self, genome: SyncGenome) -> Any:
        assert isinstance(genome, BinarySync)
        return {"bits": genome.bits}

    def from_json(self, data: Any) -> BinarySync:
        bits = str(data["bits"])
        if len(bits) != LEGS * (1 + self.phase_bits) or set(bits) - {"0", "1"}:
            raise ValueError(f"bad binary sync genome {bits!r}")
        return BinarySync(bits)


def make_codec(
    representation: str,
    *,
    max_denominator: int = 11,
    phase_bits: int = 10,
    crossover_p: float = 0.9,
    mutation_p: float = 0.1,
    bit_mutation_p: float = 0.005,
) -> RationalCodec | BinaryCodec:
    if representation == "rational":
        return RationalCodec(max_denominator, crossover_p, mutation_p)
    if representation == "binary":
        return BinaryCodec(phase_bits, crossover_p, bit_mutation_p)
    raise ValueError(f"unknown sync representation {representation!r}")


_FRACTION = re.compile(r"(\d+)/(\d+)\Z")
_DECIMAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")


def parse_sync_item(text: str) -> tuple[bool, float]:
    """`+:1/4` → (False, 0.25); `-:0.5` → (True, 0.5). Columns in errors are 1-based in `text`."""
    stripped = text.lstrip()
    offset = len(text) - len(stripped)
    stripped = stripped.rstrip()
    if not stripped:
        raise SyncSpecError("empty item: expected dir:phase, e.g. +:1/4", column=offset + 1)
    if stripped[0] not in "+-":
        raise SyncSpecError(f"direction must be + or -, got {stripped[0]!r}", column=offset + 1)
    if stripped[1:2] != ":":
        raise SyncSpecError("expected ':' after the direction", column=offset + 2)
    phase_text = stripped[2:]
    column = offset + 3
    if (match := _FRACTION.match(phase_text)) is not None:
        if int(match.group(2)) == 0:
            raise SyncSpecError(f"zero denominator in {phase_text!r}", column=column)
        value = Fraction(int(match.group(1)), int(match.group(2)))
    elif _DECIMAL.match(phase_text):
        value = Fraction(phase_text)
    else:
        raise SyncSpecError(
            f"phase must be a fraction like 1/4 or a decimal, got {phase_text!r}", column=column
        )
    if not 0 <= value < 1:
        raise SyncSpecError(f"phase must be in [0, 1), got {phase_text}", column=column)
    return stripped[0] == "-", float(value)


def parse_sync_spec(text: str) -> Decoded:
    """`+:0,+:1/2,-:1/4,-:3/4` (legs FL, FR, BL, BR) → (reversed ×4, phases ×4)."""
    items = text.split(",")
    if len(items) != LEGS:
        raise SyncSpecError(
            f"expected {LEGS} comma-separated dir:phase items (FL,FR,BL,BR), got {len(items)}",
            column=1 if len(items) < LEGS else sum(len(i) + 1 for i in items[:LEGS]),
        )
    flags: list[bool] = []
    phases: list[float] = []
    start = 0
    for item in items:
        try:
            flag, phase = parse_sync_item(item)
        except SyncSpecError as exc:
            raise SyncSpecError(exc.reason, column=start + exc.column) from None
        flags.append(flag)
        phases.append(phase)
        start += len(item) + 1
    return tuple(flags), tuple(phases)


# Memoised: a generation's snapshot writes every EA-s individual's phases, mostly the same
# rationals generation after generation, and limit_denominator on a float is slow
# (docs/measurements.md, the `timeit` row of _phase_text).
@lru_cache(maxsize=1 << 14)
def _phase_text(phase: float) -> str:
    exact = Fraction(phase)
    short = exact.limit_denominator(1 << 20)
    if short == exact:
        return (
            str(short.numerator)
            if short.denominator == 1
            else f"{short.numerator}/{short.denominator}"
        )
    near = Fraction(phase).limit_denominator(1000)
    return f"{near.numerator}/{near.denominator}" if float(near) == phase else repr(float(phase))


def format_sync_spec(
    reversed_: tuple[bool, ...] | list[bool], phases: tuple[float, ...] | list[float]
) -> str:
    """Inverse of parse_sync_spec: fractions where the float is one exactly (1/3 → '1/3')."""
    return ",".join(
        f"{'-' if r else '+'}:{_phase_text(p)}" for r, p in zip(reversed_, phases, strict=True)
    )
