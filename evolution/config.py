"""Configuration of the two co-evolving populations (thesis chapter 5)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from evolution.exceptions import UnknownFunctionSetError
from evolution.functions import get_function_set
from evolution.lisp import parse_program_file
from evolution.sync import BinaryCodec, RationalCodec, make_codec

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

    # ge=1, not 2: the sync experiment (thesis 7.1.4) runs a one-program EA-f population.
    population: int = Field(default=500, ge=1, le=20_000)
    segments: int = Field(default=3, ge=1, le=3)
    function_set: str = Field(
        default="gaitlab-1", max_length=64, description="registered name, see evolution.functions"
    )
    init_min_depth: int = Field(default=2, ge=1, le=10)
    init_max_depth: int = Field(default=5, ge=1, le=10)  # thesis 5.1.3
    tournament_size: int = Field(default=7, ge=1, le=100)  # thesis 5.1.4
    bloat_r: float = Field(default=0.9, ge=0, le=1, description="share of tournaments on fitness")
    crossover_p: float = Field(default=0.9, ge=0, le=1)  # thesis 5.1.5
    mutation_p: float = Field(default=0.005, ge=0, le=1)  # thesis 5.1.5
    max_depth: int = Field(default=17, ge=2, le=30)  # Koza's static limit
    max_size: int = Field(default=2000, ge=3, le=100_000, description="nodes per tree")
    erc_low: float = Field(default=-1.0, ge=-1000, le=1000)
    erc_high: float = Field(default=1.0, ge=-1000, le=1000)
    elitism: int = Field(default=0, ge=0, le=100, description="best kept unchanged; thesis: 0")

    @field_validator("function_set")
    @classmethod
    def _known_set(cls, name: str) -> str:
        try:
            get_function_set(name)
        except UnknownFunctionSetError as exc:
            raise ValueError(str(exc)) from None
        return name

    @model_validator(mode="after")
    def _ordered(self) -> ProgramsConfig:
        if not self.init_min_depth <= self.init_max_depth <= self.max_depth:
            raise ValueError("need init_min_depth <= init_max_depth <= max_depth")
        if self.erc_low > self.erc_high:
            raise ValueError("erc_low exceeds erc_high")
        return self


class SyncConfig(_Frozen):
    """EA-s: per-leg direction and phase shift (thesis section 5.2)."""

    enabled: bool = True
    population: int = Field(default=40, ge=2, le=5000)
    representation: Literal["rational", "binary"] = "rational"
    model: Literal["steady", "generational"] = "steady"
    tournament_size: int = Field(default=3, ge=1, le=100)  # thesis 5.2.3
    max_denominator: int = Field(default=11, ge=1, le=1000)  # thesis 5.2.1.1: denominator < 12
    phase_bits: int = Field(default=10, ge=1, le=30)  # thesis 5.2.1.2
    bit_mutation_p: float = Field(default=0.005, ge=0, le=1)  # thesis 5.2.5.2
    mutation_p: float = Field(default=0.1, ge=0, le=1, description="rational: per offspring")
    crossover_p: float = Field(default=0.9, ge=0, le=1)
    start_generation: int = Field(default=20, ge=0, le=100_000)  # thesis 5.3.2
    breed_every: int = Field(default=2, ge=1, le=1000)  # thesis 5.3.2
    offspring: int = Field(default=30, ge=1, le=5000)  # thesis 5.3.2
    # Thesis 5.2.2 breeds one EA-s individual at a time (1): it can breed with the others at
    # once, but each waits for its own evaluations. Larger batches are bred together and
    # evaluated in one ask round, then inserted one by one (each still replacing the worst).
    steady_batch: int = Field(
        default=1,
        ge=1,
        le=5000,
        description="steady state: EA-s offspring bred and evaluated together",
    )
    random_partners: int = Field(default=3, ge=0, le=1000, description="besides best and worst")
    orphan_penalty: float = Field(default=1000.0, ge=0, le=1e9)

    def codec(self) -> RationalCodec | BinaryCodec:
        """The genome codec (representation and operators) these settings describe."""
        return make_codec(
            self.representation,
            max_denominator=self.max_denominator,
            phase_bits=self.phase_bits,
            crossover_p=self.crossover_p,
            mutation_p=self.mutation_p,
            bit_mutation_p=self.bit_mutation_p,
        )


class CoevolutionConfig(_Frozen):
    """How the populations are linked (thesis section 5.3.1)."""

    relink_every: int = Field(
        default=20, ge=0, le=100_000, description="0 disables the local search"
    )
    relink_candidates: Annotated[int, Field(ge=1, le=100_000)] | Literal["all"] = Field(
        default=5, description="EA-s partners tried per EA-f individual in the local search"
    )


class GaitConfig(_Frozen):
    """The gait phase x_leg(t) = 2*pi*frac(s*t/T + shift) (thesis 5.2.1; docs/thesis.md)."""

    period: float = Field(default=1.0, gt=0.01, le=100, description="gait period T, s")


class EvolutionConfig(_Frozen):
    """Everything the pure engine needs to run a whole co-evolution."""

    generations: int = Field(default=200, ge=1, le=100_000)
    programs: ProgramsConfig = ProgramsConfig()
    sync: SyncConfig = SyncConfig()
    coevolution: CoevolutionConfig = CoevolutionConfig()
    gait: GaitConfig = GaitConfig()
    # The synchronisation experiment (thesis 7.1.4): EA-f replaced by one fixed program,
    # given as LISP text (one s-expression per segment).
    fixed_program: str | None = Field(default=None, max_length=100_000)
    # The synchronisation experiment compares EA-s models "for the same number of
    # evaluations": with a fixed program every generation breeds sync.population EA-s
    # individuals in either model, so equal generations already mean equal evaluations;
    # this budget is the explicit form (checked when a generation completes).
    max_evaluations: int | None = Field(
        default=None,
        ge=1,
        le=10**12,
        description="finish at the first generation end at or past this",
    )

    @model_validator(mode="after")
    def _consistent(self) -> EvolutionConfig:
        if self.fixed_program is not None:
            if not self.sync.enabled:
                raise ValueError("fixed_program with sync disabled leaves nothing to evolve")
            parse_program_file(
                self.fixed_program,
                function_set=self.programs.function_set,
                segments=self.programs.segments,
                max_nodes=self.programs.max_size,
                max_depth=self.programs.max_depth,
            )
        return self
