"""db.packing: what it packs unpacks to the same text, and the frozen form stays readable."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from db.packing import DEFLATE_1, RAW, pack_json, pack_text, unpack_json, unpack_text

PROGRAMS = "(+ (sin (* 0.5 x)) (cos x))\n(* x x)\n(abs (- x 0.25))"
# Packed once when DICTIONARY_1 was written: a changed dictionary would make every stored
# row unreadable, so this must still decode.
FROZEN = bytes.fromhex("01833911e8285008c17d0af624c4235c90908738d9c854531300")


@given(st.text())
def test_any_text_unpacks_to_itself(text: str) -> None:
    assert unpack_text(pack_text(text)) == text


@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
        lambda inner: st.lists(inner) | st.dictionaries(st.text(), inner),
        max_leaves=20,
    )
)
def test_any_json_value_unpacks_to_itself(value: object) -> None:
    assert unpack_json(pack_json(value)) == value


def test_a_pair_takes_less_than_half_its_text() -> None:
    pair = {
        "programs": [
            "(- (* -0.8675136212333967 x) (* x x))",
            "(cos (* x x))",
            "(* (- (- 0.18845886971034775 0.14488145221483073) (* x x)) (sin (* x x)))",
        ],
        "function_set": "gaitlab-1",
        "reversed": [False, True, False, True],
        "phases": [0.7142857142857143, 0.2727272727272727, 0.7777777777777778, 0.625],
    }
    text = json.dumps(pair, separators=(",", ":"))
    packed = pack_json(pair)
    assert packed[0] == DEFLATE_1
    assert len(packed) < len(text) / 2


def test_text_that_would_not_shrink_is_kept_as_it_is() -> None:
    assert pack_text("") == bytes((RAW,))
    assert pack_text("+:1/3") == bytes((RAW,)) + b"+:1/3"


def test_the_frozen_form_still_reads() -> None:
    # Only reading is pinned: another zlib build may deflate the same text to other bytes
    # (any of which inflate to it), so what pack_text writes is not compared with FROZEN.
    assert unpack_text(FROZEN) == PROGRAMS


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "empty"),
        (bytes((7,)) + b"x", "unknown tag 7"),
        (FROZEN[:-4], "cut short"),
        (bytes((DEFLATE_1,)) + b"\xff\xff\xff", "packed text"),
    ],
    ids=["empty", "unknown-tag", "truncated", "not-deflate"],
)
def test_what_is_not_a_packed_form_is_refused(data: bytes, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        unpack_text(data)
