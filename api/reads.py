"""One read model of a run: what GET /runs/... serves, as keyword-only reads.

Each returns None when there is nothing to read; only a route turns that into a 404. The
API's routes and gaitlab.app's RunReader (the reproduction, the report) read through
these, so a run looks the same from every side; a run's generations are
api.generations.generations_out.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy.orm import Session

from api.queries import driving_seconds
from api.schemas import RunDetail
from api.schemas_pairs import Trajectory
from api.topview import top_view
from api.views import run_detail
from db import queries
from db.models import Champion, Run

__all__ = ["read_run", "read_trajectory", "run_detail_of", "trajectory_of"]


def run_detail_of(*, session: Session, run: Run) -> RunDetail:
    """The run as GET /runs/{id} shows it, with its driving time."""
    driving = driving_seconds(session=session, run_ids=[run.id]).get(run.id, 0.0)
    return run_detail(run, driving)


def read_run(*, session: Session, run_id: int) -> RunDetail | None:
    """The run as GET /runs/{id} shows it; None if there is no such run."""
    run = queries.get_run(session=session, run_id=run_id)
    return None if run is None else run_detail_of(session=session, run=run)


def trajectory_of(run: Run, champion: Champion) -> Trajectory | None:
    """The champion's sampled path (centre block [t, x, y, z]), its distance from the start
    on the floor over time and what a top view draws around it; None if its result kept
    no trajectory."""
    result: dict[str, Any] = champion.result or {}
    points = [[float(v) for v in row] for row in result.get("trajectory") or []]
    if not points:
        return None
    x0, y0 = points[0][1], points[0][2]
    distance = [[row[0], math.hypot(row[1] - x0, row[2] - y0)] for row in points]
    tips = [[float(v) for v in row] for row in result.get("tip_trajectory") or []]
    return Trajectory(
        run_id=run.id,
        columns=["t", "x", "y", "z"],
        points=points,
        distance=distance,
        tip_points=tips,
        **top_view(run.config, points[0]),
    )


def read_trajectory(*, session: Session, run_id: int) -> Trajectory | None:
    """The champion's trajectory; None if there is no such run, no champion yet, or its
    champion kept no trajectory."""
    run = queries.get_run(session=session, run_id=run_id)
    champion = None if run is None else queries.get_champion(session=session, run_id=run_id)
    return None if run is None or champion is None else trajectory_of(run, champion)
