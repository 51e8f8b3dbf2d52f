"""Drives a client that openapi-python-client generated from /openapi.json (run by
test_generated_client.py, in the generator's own environment, with the generated package
`gaitlab_client` on sys.path). Prints one JSON document of what it saw."""

from __future__ import annotations

import json
import sys
import time
import uuid
import zipfile
from pathlib import Path
from typing import Any


def main(base_url: str, token: str, seeded_run: int, video_out: str) -> dict[str, Any]:
    from gaitlab_client import AuthenticatedClient
    from gaitlab_client.api.champions import (
        export_champion,
        get_champion,
        get_champion_bundle,
        get_champion_video,
        render_champion_video,
    )
    from gaitlab_client.api.runs import create_run, get_run, list_runs, pause_run
    from gaitlab_client.models import (
        ExportChampionFormat,
        RenderPending,
        RunDetail,
        RunFromPreset,
        RunList,
        StatusChange,
        ValidationProblem,
    )
    from gaitlab_client.types import File

    seen: dict[str, Any] = {}
    client = AuthenticatedClient(base_url=base_url, token=token, timeout=60.0)
    with client:
        body = RunFromPreset.from_dict(
            {
                "preset": "demo",
                "overrides": {"coevolution.relink_candidates": 2, "generations": 3},
                "seed": 4,
                "name": "generated client",
            }
        )
        key = str(uuid.uuid4())
        created = create_run.sync_detailed(client=client, body=body, idempotency_key=key)
        assert isinstance(created.parsed, RunDetail), created.content
        run = created.parsed
        again = create_run.sync_detailed(client=client, body=body, idempotency_key=key)
        seen["created"] = [int(created.status_code), int(again.status_code)]
        seen["same_run"] = isinstance(again.parsed, RunDetail) and again.parsed.id == run.id
        seen["relink_candidates"] = run.config.evolution.coevolution.relink_candidates

        everything = RunFromPreset.from_dict(
            {"preset": "demo", "overrides": {"coevolution.relink_candidates": "all"}}
        )
        other = create_run.sync(client=client, body=everything)
        assert isinstance(other, RunDetail), other
        relink = other.config.evolution.coevolution.relink_candidates
        seen["relink_all"] = getattr(relink, "value", relink)

        page = list_runs.sync(client=client, limit=10)
        assert isinstance(page, RunList), page
        seen["listed"] = sorted(item.id for item in page.items)
        shown = get_run.sync(client=client, run_id=run.id)
        assert isinstance(shown, RunDetail), shown
        seen["shown"] = [shown.id, str(shown.status.value), shown.name]
        # An optional body: openapi-python-client 0.29 sends its UNSET marker when it is
        # left out, so a client passes one (or None).
        reason = StatusChange(reason="paused by a generated client")
        paused = pause_run.sync(client=client, run_id=run.id, body=reason)
        assert isinstance(paused, RunDetail), paused
        seen["paused"] = [str(paused.status.value), paused.reason]
        refused = get_run.sync(client=client, run_id=0)
        seen["refused"] = type(refused).__name__ if isinstance(refused, ValidationProblem) else None

        champion = get_champion.sync(client=client, run_id=seeded_run)
        seen["champion_programs"] = list(champion.programs)  # type: ignore[union-attr]
        lisp = export_champion.sync_detailed(
            client=client, run_id=seeded_run, format_=ExportChampionFormat.LISP
        )
        seen["export"] = [int(lisp.status_code), lisp.headers.get("content-disposition")]
        seen["export_text"] = lisp.content.decode()

        started = render_champion_video.sync(client=client, run_id=seeded_run)
        assert isinstance(started, RenderPending), started
        seen["render"] = str(started.status.value)
        deadline = time.monotonic() + 240
        while True:
            answer = get_champion_video.sync_detailed(client=client, run_id=seeded_run)
            if answer.status_code != 202 or time.monotonic() > deadline:
                break
            time.sleep(1)
        seen["video_status"] = int(answer.status_code)
        seen["video_is_file"] = isinstance(answer.parsed, File)
        payload = answer.parsed.payload.read()  # type: ignore[union-attr]
        Path(video_out).write_bytes(payload)
        seen["video_bytes"] = len(payload)

        bundle = get_champion_bundle.sync(client=client, run_id=seeded_run)
        seen["bundle_is_file"] = isinstance(bundle, File)
        assert isinstance(bundle, File), bundle
        with zipfile.ZipFile(bundle.payload) as archive:
            seen["bundle_names"] = sorted(archive.namelist())
    return seen


if __name__ == "__main__":
    url, token, run_id, out = sys.argv[1:5]
    print(json.dumps(main(url, token, int(run_id), out)))
