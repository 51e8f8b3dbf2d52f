"""Leg order and segment count of the 17-block creature (thesis 2.3 and 5.2.1.2).

The one place they are written: the EA-s genome (one gene per leg), the joint-target array
(column leg * SEGMENTS + segment), the robot builder and the API's leg names all read them.
"""

from __future__ import annotations

__all__ = ["JOINTS", "LEGS", "LEG_NAMES", "SEGMENTS", "column", "is_left"]

# front-left, front-right, back-left, back-right: the thesis's order (5.2.1.2)
LEG_NAMES: tuple[str, ...] = ("FL", "FR", "BL", "BR")
LEGS = len(LEG_NAMES)
SEGMENTS = 3  # actuated blocks per leg (thesis 2.3)
JOINTS = LEGS * SEGMENTS  # columns of a joint-target array


def column(leg: int, segment: int) -> int:
    """The target-array column of a leg's segment."""
    return leg * SEGMENTS + segment


def is_left(leg: int) -> bool:
    """Left legs are the reference; right legs mirror them."""
    return LEG_NAMES[leg][1] == "L"
