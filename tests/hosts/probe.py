"""What the partition tests run inside a host's namespace (`python -m tests.hosts.probe`).

The machine's own namespace cannot reach the test subnet, so each look at the database or
Redis, and the coordinator itself, runs on a host: `create` a run, `drive` it as a
coordinator process (an RQ dispatcher whose jobs wait at a gate file, so a fault can
strike while every worker holds a batch), read its `outcome`, or list the `workers` on a
queue with the jobs each has done. Every command prints one JSON document.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _create(args: argparse.Namespace) -> Any:
    from core.config import ExperimentConfig
    from tests.scheduler.runs import create_run

    config = ExperimentConfig.model_validate_json(Path(args.config).read_text())
    return {"run_id": create_run(os.environ["DATABASE_URL"], config)}


def _drive(args: argparse.Namespace) -> Any:
    from core.config import ExperimentConfig
    from dispatch.backends import RQDispatcher
    from gaitlab.wiring.database import open_database
    from tests.scheduler.fleet import GATED_JOB
    from tests.scheduler.runs import drive, make_settings

    url = os.environ["DATABASE_URL"]
    with open_database(url).begin() as session:
        from db.models import Run

        run = session.get(Run, args.run_id)
        assert run is not None
        config = ExperimentConfig.model_validate(run.config)
    d = config.dispatch
    dispatcher = RQDispatcher(
        os.environ["REDIS_URL"],
        queue=os.environ["GAITLAB_QUEUE"],
        job_timeout=d.job_timeout,
        max_attempts=d.max_attempts,
        stale_seconds=d.stale_seconds,
        job_function=GATED_JOB,
    )
    status = drive(url, args.run_id, dispatcher, make_settings(Path(args.home)))
    return {"status": status}


def _outcome(args: argparse.Namespace) -> Any:
    from tests.scheduler.runs import outcome

    return outcome(os.environ["DATABASE_URL"], args.run_id)


def _workers(args: argparse.Namespace) -> Any:
    from redis import Redis
    from rq import Queue, Worker

    connection = Redis.from_url(os.environ["REDIS_URL"], socket_connect_timeout=5)
    try:
        queue = Queue(os.environ["GAITLAB_QUEUE"], connection=connection)
        return {
            w.name: {"pid": w.pid, "done": w.successful_job_count, "job": w.get_current_job_id()}
            for w in Worker.all(queue=queue)
        }
    finally:
        connection.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.hosts.probe", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    create = commands.add_parser("create", help="create a run from a config JSON file")
    create.add_argument("config")
    drive = commands.add_parser("drive", help="drive a run to its end as a coordinator")
    drive.add_argument("run_id", type=int)
    drive.add_argument("--home", required=True)
    for name in ("outcome",):
        commands.add_parser(name, help="what must equal an undisturbed run").add_argument(
            "run_id", type=int
        )
    commands.add_parser("workers", help="the workers on GAITLAB_QUEUE and their jobs")
    args = parser.parse_args(argv)
    handlers = {"create": _create, "drive": _drive, "outcome": _outcome, "workers": _workers}
    json.dump(handlers[args.command](args), sys.stdout, default=str)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
