"""Text the database keeps packed: raw deflate with a preset dictionary of gaitlab's words.

An evaluation row keeps its pair (three LISP programs and the legs' sync as JSON, about
430 bytes of text) and an individual row its program (about 275 bytes for EA-f). That text
was half of PostgreSQL's bytes per evaluation: an evaluation row is written when it is
sent and again with its result, and the version the result replaces keeps the text too.
Deflate alone saves little on a few hundred bytes (it has nothing to refer back to yet);
with a preset dictionary holding the pair's JSON skeleton and the function set's words it
takes about 60 % off a pair and 50 % off a program, for about 14 us of CPU to pack and 3 to
unpack. Text that would not shrink is kept as it is.

The form is one tag byte, then the body: RAW (UTF-8 text) or DEFLATE_1 (raw deflate, no
zlib header, with DICTIONARY_1). What was written with a dictionary must be read with it
for good, so DICTIONARY_1 is frozen: a better one gets a new tag beside it.
"""

from __future__ import annotations

import json
import zlib
from typing import Any

__all__ = ["DICTIONARY_1", "pack_json", "pack_text", "unpack_json", "unpack_text"]

RAW = 0
DEFLATE_1 = 1

# Deflate finds matches at most 32 kB back and codes near ones shorter, so what is most
# likely to repeat comes last: the function set's words (gaitlab-1: + - * / sin cos abs
# max min, the variable x, constants from (-1, 1)), then a pair's JSON skeleton.
DICTIONARY_1 = (
    b"(max (min (abs (/ (cos (sin (* (- (+ x x)) x)) x))) -0.0 0.1 0.2 0.3 0.4 0.5 0.6 0.7 "
    b"0.8 0.9 (- (* x x) (+ x 0.) (* x -0.) (sin (* x x)) (cos (* x x))\n(sin (cos x))\n"
    b'{"programs":["(* x x)","(+ (sin x) (cos x))","(* (- x 0.5) (sin x))"],'
    b'"function_set":"gaitlab-1","reversed":[false,true,false,true],'
    b'"phases":[0.5,0.25,0.75,0.1,0.2,0.3,0.4,0.6,0.7,0.8,0.9'
)

# Level 6; memLevel 4 packs these short texts as small as the default 8 does at a third of
# the CPU (the larger hash tables cost more to set up than a few hundred bytes repay).
_LEVEL, _MEMORY = 6, 4


def pack_text(text: str) -> bytes:
    """`text` in its packed form: deflated with DICTIONARY_1, or as it is if that is shorter."""
    raw = text.encode("utf-8")
    packer = zlib.compressobj(
        _LEVEL, zlib.DEFLATED, -zlib.MAX_WBITS, _MEMORY, zlib.Z_DEFAULT_STRATEGY, DICTIONARY_1
    )
    packed = packer.compress(raw) + packer.flush()
    if len(packed) < len(raw):
        return bytes((DEFLATE_1,)) + packed
    return bytes((RAW,)) + raw


def unpack_text(data: bytes) -> str:
    """The text of a packed form; ValueError if it is not one."""
    if not data:
        raise ValueError("packed text: empty (no tag byte)")
    tag, body = data[0], bytes(data[1:])
    if tag == RAW:
        return body.decode("utf-8")
    if tag == DEFLATE_1:
        unpacker = zlib.decompressobj(-zlib.MAX_WBITS, DICTIONARY_1)
        try:
            raw = unpacker.decompress(body) + unpacker.flush()
        except zlib.error as error:
            raise ValueError(f"packed text: {error}") from error
        if not unpacker.eof:
            raise ValueError("packed text: the deflate stream is cut short")
        return raw.decode("utf-8")
    raise ValueError(f"packed text: unknown tag {tag} (this gaitlab reads tags 0 and 1)")


def pack_json(value: Any) -> bytes:
    """A JSON value as compact text, packed."""
    return pack_text(json.dumps(value, separators=(",", ":")))


def unpack_json(data: bytes) -> Any:
    return json.loads(unpack_text(data))
