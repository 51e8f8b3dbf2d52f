"""Model helpers: the engine-state codec and the vocabularies stored as strings."""

from __future__ import annotations

import json
import math
import zlib
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.keys import cache_key
from db.models import (
    ArtifactStatus,
    EvaluationStatus,
    RunStatus,
    decode_state,
    encode_state,
    key_bytes,
)

_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
    lambda children: st.lists(children) | st.dictionaries(st.text(), children),
    max_leaves=30,
)


# Both checks are wall-clock: on a loaded machine the nested strategy is slow to draw.
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.text(), _json))
def test_state_round_trips_exactly(state: dict[str, Any]) -> None:
    assert decode_state(encode_state(state)) == state


def test_state_keeps_floats_and_big_ints_bit_for_bit() -> None:
    state = {"rng": {"state": 2**127 + 12345, "inc": 2**64 - 1}, "x": [0.1 + 0.2, 1e-310, -0.0]}
    back = decode_state(encode_state(state))
    assert back == state
    assert math.copysign(1.0, back["x"][2]) == -1.0
    assert back["x"][0].hex() == (0.1 + 0.2).hex()


def test_state_is_compressed_json() -> None:
    state = {"population": ["(+ x 1.0)"] * 500}
    data = encode_state(state)
    assert len(data) < len(json.dumps(state)) / 10
    assert json.loads(zlib.decompress(data)) == state


def test_a_state_must_be_an_object() -> None:
    with pytest.raises(ValueError, match="JSON object"):
        decode_state(zlib.compress(b"[1, 2]"))


def test_statuses_are_their_strings() -> None:
    assert RunStatus("paused") is RunStatus.PAUSED and RunStatus.PAUSED == "paused"
    # An evaluation is written once, finished: none waits in the database.
    assert [s.value for s in EvaluationStatus] == ["done", "failed"]
    assert [s.value for s in ArtifactStatus] == ["rendering", "ready", "failed"]


@given(st.binary(max_size=32))
def test_a_hex_key_is_kept_as_its_bytes(data: bytes) -> None:
    assert key_bytes(data.hex()) == data


def test_a_cache_key_takes_half_its_text() -> None:
    pair = {"programs": ["x"], "function_set": "gaitlab-1", "reversed": [False], "phases": [0.5]}
    key = cache_key("setup", pair)
    assert len(key_bytes(key)) == len(key) // 2


@pytest.mark.parametrize("key", ["ABCD", "abc", "key-1", "ab cd", "0x12"])
def test_a_key_that_is_not_lowercase_hex_is_refused(key: str) -> None:
    with pytest.raises(ValueError, match="lowercase hex digest"):
        key_bytes(key)
