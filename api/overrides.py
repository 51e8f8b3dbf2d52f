"""What POST /evaluate lets a caller change, built from the config models' own fields.

A bound lives on the config's Field (sim.config.SimConfig, evolution.config.GaitConfig,
sim.config.RobotConfig) and /evaluate takes it from there; the one place it is tighter is
EVALUATE_CAPS, with its reason.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Annotated, Any

from annotated_types import BaseMetadata, Ge, Gt, Le, Lt
from pydantic import BaseModel, ConfigDict, Field, create_model

from evolution.config import GaitConfig
from sim.config import RobotConfig, SimConfig

__all__ = [
    "EVALUATE_CAPS",
    "SIM_OVERRIDES",
    "Period",
    "RobotKind",
    "SimOverrides",
    "config_field",
]

# POST /evaluate runs its episode while the caller waits, answered within
# GAITLAB_EVALUATE_TIMEOUT, where a run's evaluations are jobs with the run's own timeout.
# The physics steps of an episode grow with duration * substeps / control_dt, so these
# three are held tighter than a run's; a longer or finer episode belongs in a run.
EVALUATE_CAPS: Mapping[str, tuple[BaseMetadata, ...]] = {
    "duration": (Le(60),),
    "substeps": (Le(20),),
    "control_dt": (Ge(0.001),),
}
SIM_OVERRIDES = ("duration", "control_dt", "substeps", "trajectory_every")

_LOWER = (Gt, Ge)
_UPPER = (Lt, Le)


def _capped(metadata: Iterable[Any], caps: Iterable[BaseMetadata]) -> list[Any]:
    """The config's constraints with each cap in place of the bound on its side."""
    out = list(metadata)
    for cap in caps:
        side = _LOWER if isinstance(cap, _LOWER) else _UPPER
        out = [m for m in out if not isinstance(m, side)] + [cap]
    return out


def config_field(config: type[BaseModel], name: str, caps: Iterable[BaseMetadata] = ()) -> Any:
    """The type of `config`'s field `name` with its constraints (and `caps`), as an
    `Annotated` type a request model can declare."""
    info = config.model_fields[name]
    metadata = _capped(info.metadata, caps)
    return Annotated[(info.annotation, *metadata)] if metadata else info.annotation


def _override_model(
    name: str, config: type[BaseModel], fields: Iterable[str], doc: str
) -> type[BaseModel]:
    """A model of optional overrides of `config`'s `fields`, each bounded as the config's."""
    definitions: dict[str, Any] = {
        field: (
            config_field(config, field, EVALUATE_CAPS.get(field, ())) | None,
            Field(None, description=config.model_fields[field].description),
        )
        for field in fields
    }
    return create_model(
        name,
        __config__=ConfigDict(extra="forbid"),
        __doc__=doc,
        __module__=__name__,
        **definitions,
    )


SimOverrides = _override_model(
    "SimOverrides",
    SimConfig,
    SIM_OVERRIDES,
    "The simulation settings /evaluate lets a caller change (bounded for a synchronous call).",
)
Period = config_field(GaitConfig, "period")
RobotKind = config_field(RobotConfig, "kind")
