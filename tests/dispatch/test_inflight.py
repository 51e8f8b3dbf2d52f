"""The evaluations in flight, read from the batch jobs' descriptions on a real Redis."""

from __future__ import annotations

import uuid

from dispatch.backends import RQDispatcher
from dispatch.inflight import batch_description, batch_evaluations, evaluations_in_flight


def test_a_batch_description_names_its_evaluations() -> None:
    assert batch_evaluations(batch_description("gaitlab-r1-x-a1", 7)) == 7
    assert batch_evaluations(batch_description("gaitlab-r1-x-a1", 7).encode()) == 7
    assert batch_evaluations("gaitlab api worker.jobs.render_video") == 0  # not a batch
    assert batch_evaluations(None) == 0


def test_the_queued_batches_evaluations_are_in_flight_until_withdrawn(
    redis_url: str, queue_name: str
) -> None:
    batches = RQDispatcher(redis_url, queue=queue_name)
    tag = uuid.uuid4().hex[:8]
    items = [{"id": f"g0000.f.{i:04d}"} for i in range(4)]
    try:
        assert evaluations_in_flight(batches.connection, batches.queue) == 0
        batches.submit_many(
            [(f"gaitlab-test-{tag}-{n}", {"setup": {}, "items": items[:n]}) for n in (1, 4)]
        )
        assert evaluations_in_flight(batches.connection, batches.queue) == 5
        batches.forget_all()
        assert evaluations_in_flight(batches.connection, batches.queue) == 0
    finally:
        batches.close()
