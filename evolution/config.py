"""Configuration of the two co-evolving populations (thesis chapter 5, SPEC sections 3-5)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "CoevolutionConfig",
    "EvolutionConfig",
    "GaitConfig",
    "ProgramsConfig",
    "SyncConfig",
]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class ProgramsConfig(_Frozen):
    """EA-f: one GP tree per leg segment, generational (thesis section 5.1)."""

    population: int = Field(500, ge=2, le=20_000)
    segments: int = Field(3, ge=1, le=3)
    function_set: str = Field("gaitlab-1", max_length=64)
    init_min_depth: int = Field(2, ge=1, le=10)
    init_max_depth: int = Field(5, ge=1, le=10)  # thesis 5.1.3
    tournament_size: int = Field(7, ge=1, le=100)  # thesis 5.1.4
    bloat_r: float = Field(0.9, ge=0, le=1, description="share of tournaments on fitness")
    crossover_p: float = Field(0.9, ge=0, le=1)  # thesis 5.1.5
    mutation_p: float = Field(0.005, ge=0, le=1)  # thesis 5.1.5
    max_depth: int = Field(17, ge=2, le=30)  # Koza's static limit
    max_size: int = Field(2000, ge=3, le=100_000, description="nodes per tree")
    erc_low: float = Field(-1.0, ge=-1000, le=1000)
    erc_high: float = Field(1.0, ge=-1000, le=1000)
    elitism: int = Field(0, ge=0, le=100, description="best kept unchanged; thesis: 0")


class SyncConfig(_Frozen):
    """EA-s: per-leg direction and phase shift (thesis section 5.2)."""

    enabled: bool = True
    population: int = Field(40, ge=2, le=5000)
    representation: Literal["rational", "binary"] = "rational"
    model: Literal["steady", "generational"] = "steady"
    tournament_size: int = Field(3, ge=1, le=100)  # thesis 5.2.3
    max_denominator: int = Field(11, ge=1, le=1000)  # thesis 5.2.1.1: denominator < 12
    phase_bits: int = Field(10, ge=1, le=30)  # thesis 5.2.1.2
    bit_mutation_p: float = Field(0.005, ge=0, le=1)  # thesis 5.2.5.2
    mutation_p: float = Field(0.1, ge=0, le=1, description="rational: per offspring")
    crossover_p: float = Field(0.9, ge=0, le=1)
    start_generation: int = Field(20, ge=0, le=100_000)  # thesis 5.3.2
    breed_every: int = Field(2, ge=1, le=1000)  # thesis 5.3.2
    offspring: int = Field(30, ge=1, le=5000)  # thesis 5.3.2
    random_partners: int = Field(3, ge=0, le=1000, description="besides best and worst")
    orphan_penalty: float = Field(1000.0, ge=0, le=1e9)


class CoevolutionConfig(_Frozen):
    """How the populations are linked (thesis section 5.3.1)."""

    relink_every: int = Field(20, ge=0, le=100_000, description="0 disables the local search")
    relink_candidates: int | Literal["all"] = Field(
        5, description="EA-s partners tried per EA-f individual in the local search"
    )


class GaitConfig(_Frozen):
    """The gait phase x_leg(t) = 2*pi*frac(s*t/T + shift) of SPEC section 3."""

    period: float = Field(1.0, gt=0.01, le=100, description="gait period T, s")


class EvolutionConfig(_Frozen):
    """Everything the pure engine needs to run a whole co-evolution."""

    generations: int = Field(200, ge=1, le=100_000)
    programs: ProgramsConfig = ProgramsConfig()
    sync: SyncConfig = SyncConfig()
    coevolution: CoevolutionConfig = CoevolutionConfig()
    gait: GaitConfig = GaitConfig()
    # The synchronisation experiment (thesis 7.1.4): EA-f replaced by one fixed program,
    # given as LISP text (one s-expression per segment).
    fixed_program: str | None = Field(None, max_length=100_000)
