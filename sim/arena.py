"""The desk: a flat floor with four low walls (thesis section 6.3.1)."""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from sim.config import ArenaConfig

__all__ = ["BuiltArena", "build_arena", "wall_boxes"]

Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # centre, half extents


@dataclass(frozen=True)
class BuiltArena:
    """The static bodies of one client's arena."""

    floor: int
    walls: int  # -1 when wall_height is 0


def wall_boxes(arena: ArenaConfig) -> tuple[Box, ...]:
    """The four walls as (centre, half extents); their inner faces lie at ±half_size."""
    if arena.wall_height <= 0:
        return ()
    s = arena.half_size
    t = arena.wall_thickness / 2.0
    h = arena.wall_height / 2.0
    long = s + arena.wall_thickness
    return (
        ((s + t, 0.0, h), (t, long, h)),
        ((-s - t, 0.0, h), (t, long, h)),
        ((0.0, s + t, h), (long, t, h)),
        ((0.0, -s - t, h), (long, t, h)),
    )


def build_arena(client: int, arena: ArenaConfig, *, visual: bool = False) -> BuiltArena:
    """Create the floor (its top face at z = 0) and the walls (one static compound body)."""
    # A box, not GEOM_PLANE: a plane body costs about 6 ms of a fresh world, a box 0.2 ms.
    reach, depth = arena.floor_half_size, 0.5
    slab = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=[reach, reach, depth], physicsClientId=client
    )
    floor = p.createMultiBody(0.0, slab, -1, (0.0, 0.0, -depth), physicsClientId=client)
    p.changeDynamics(floor, -1, lateralFriction=arena.friction, physicsClientId=client)
    boxes = wall_boxes(arena)
    walls = -1
    if boxes:
        shape = p.createCollisionShapeArray(
            [p.GEOM_BOX] * len(boxes),
            halfExtents=[half for _, half in boxes],
            collisionFramePositions=[centre for centre, _ in boxes],
            physicsClientId=client,
        )
        look = -1
        if visual:
            look = p.createVisualShapeArray(
                [p.GEOM_BOX] * len(boxes),
                halfExtents=[half for _, half in boxes],
                visualFramePositions=[centre for centre, _ in boxes],
                physicsClientId=client,
            )
        walls = p.createMultiBody(0.0, shape, look, physicsClientId=client)
        p.changeDynamics(walls, -1, lateralFriction=arena.friction, physicsClientId=client)
    return BuiltArena(floor=floor, walls=walls)
