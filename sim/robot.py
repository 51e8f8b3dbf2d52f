"""The 17-block creatures (thesis section 2.3): geometry computed once, built in one call."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from body.legs import JOINTS, LEGS, SEGMENTS, is_left
from sim.config import RobotConfig
from sim.geometry import Quat, RobotGeometry, Vec3
from sim.kinematics import axis_angle_quat, block_corners, link_frames

__all__ = [
    "BuiltRobot",
    "RobotGeometry",
    "build_robot",
    "geometry",
    "link_frames",
    "rest_targets",
]

_IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
_BLOCK_COLOURS = {
    "torso": (0.25, 0.45, 0.85, 1.0),
    "centre": (0.95, 0.65, 0.15, 1.0),
    "leg": (0.7, 0.7, 0.72, 1.0),
    "tip": (0.85, 0.25, 0.25, 1.0),
}


def _mirror_axis(axis: Vec3) -> Vec3:
    # A hinge axis is a pseudo-vector: mirroring y -> -y maps (ax, ay, az) to (-ax, ay, -az),
    # which is what makes the same angle give the mirrored motion on a right leg.
    return (-axis[0], axis[1], -axis[2])


def _first_segment_axis(kind: str) -> Vec3:
    if kind == "crab":
        return (1.0, 0.0, 0.0)  # lengthwise axle: positive lifts the leg
    # lizard: the block is turned about the crosswise axis, its axle is vertical; -z so that
    # a positive angle swings the left leg forward.
    return (0.0, 0.0, -1.0)


@functools.lru_cache(maxsize=32)
def geometry(robot: RobotConfig) -> RobotGeometry:
    """Compute the creature's links once per (frozen, hashable) config."""
    b = robot.block_size
    n = robot.torso_blocks
    centre = n // 2
    twist = robot.torso_twist
    diagonal: Vec3 = (0.0, math.cos(twist), math.sin(twist))
    crosswise: Vec3 = (0.0, 1.0, 0.0)

    positions: list[Vec3] = []
    parents: list[int] = []
    axes: list[Vec3] = []
    roles: list[str] = []
    torso_joints: list[int] = []
    leg_joints: dict[int, list[int]] = {leg: [] for leg in range(LEGS)}
    tip_links: dict[int, int] = {}
    tip_offsets: dict[int, Vec3] = {}
    legs_on = {robot.leg_inset: (0, 1), n - 1 - robot.leg_inset: (2, 3)}  # (left, right)

    def add(position: Vec3, parent: int, axis: Vec3, role: str) -> int:
        positions.append(position)
        parents.append(parent)
        axes.append(axis)
        roles.append(role)
        return len(positions)  # the new link's PyBullet parent index

    def add_legs(block: int, parent: int) -> None:
        for leg in legs_on.get(block, ()):
            side = 1.0 if is_left(leg) else -1.0
            link = parent
            for segment in range(SEGMENTS):
                axis = _first_segment_axis(robot.kind) if segment == 0 else (1.0, 0.0, 0.0)
                role = "tip" if segment == SEGMENTS - 1 else "leg"
                link = add(
                    (0.0, side * b, 0.0), link, axis if side > 0 else _mirror_axis(axis), role
                )
                leg_joints[leg].append(link - 1)
            tip_links[leg] = link - 1
            tip_offsets[leg] = (0.0, side * b / 2.0, 0.0)

    # Links are listed depth first (each block, then its legs, then the next block out),
    # the order PyBullet stores them in, so our joint indices are PyBullet's.
    add_legs(centre, 0)
    for step in (-1, 1):
        parent = 0
        block = centre + step
        while 0 <= block < n:
            # Every block's arm docks toward the centre block, so each hinge turns about the
            # axle in the centre of the outer block. The two hinges docked onto the twisted
            # centre block follow its turned slot: the spine bends both vertically and
            # horizontally (thesis section 2.3).
            axis = diagonal if parent == 0 else crosswise
            parent = add((-step * b, 0.0, 0.0), parent, axis, "torso")  # block 0 is the front
            torso_joints.append(parent - 1)
            add_legs(block, parent)
            block += step

    columns = tuple(j for leg in range(LEGS) for j in leg_joints[leg])
    rest = [0.0] * len(positions)
    for column, joint in enumerate(columns):
        rest[joint] = robot.rest_pose[column % SEGMENTS]

    geo = RobotGeometry(
        block_size=b,
        block_mass=robot.body_mass + robot.arm_mass,
        base_twist=axis_angle_quat((1.0, 0.0, 0.0), twist),
        link_positions=tuple(positions),
        link_parents=tuple(parents),
        link_axes=tuple(axes),
        link_roles=tuple(roles),
        torso_joints=tuple(torso_joints),
        leg_joints=columns,
        tip_links=tuple(tip_links[leg] for leg in range(LEGS)),
        tip_offsets=tuple(tip_offsets[leg] for leg in range(LEGS)),
        rest_angles=tuple(rest),
        base_height=0.0,
    )
    lowest = float(block_corners(geo, np.asarray(rest))[..., 2].min())
    return _replace_height(geo, -lowest + robot.spawn_clearance)


def _replace_height(geo: RobotGeometry, height: float) -> RobotGeometry:
    fields = {name: getattr(geo, name) for name in geo.__dataclass_fields__}
    fields["base_height"] = height
    return RobotGeometry(**fields)


def rest_targets(robot: RobotConfig) -> tuple[float, ...]:
    """The 12 leg angles of the rest pose, in target-column order."""
    return tuple(robot.rest_pose[c % SEGMENTS] for c in range(JOINTS))


# Collision groups (bits) for self_collision="legs". Static bodies (floor, walls) are in
# Bullet's StaticFilter group 2 and collide with every other group.
_STATIC, _TORSO, _FIRST, _OUTER = 2, 4, 8, 16
_MASKS = {"torso": _STATIC | _OUTER, "first": _STATIC, "outer": _STATIC | _TORSO | _OUTER}
_GROUPS = {"torso": _TORSO, "first": _FIRST, "outer": _OUTER}


def _filter_self_collision(client: int, body: int, geo: RobotGeometry) -> None:
    """Outer leg segments collide with the torso and other legs; first segments and the
    torso blocks only with the world. Contacts of a first segment with the torso are
    artefacts of cube corners turning in place, and they doubled the cost of a step."""
    first = set(geo.leg_joints[0::SEGMENTS])
    for link in range(-1, geo.joint_count):
        if link == -1 or geo.link_roles[link] == "torso":
            kind = "torso"
        else:
            kind = "first" if link in first else "outer"
        p.setCollisionFilterGroupMask(
            body, link, _GROUPS[kind], _MASKS[kind], physicsClientId=client
        )


@dataclass(frozen=True)
class BuiltRobot:
    """A creature living in one PyBullet client."""

    body: int
    client: int
    geometry: RobotGeometry


def build_robot(
    client: int,
    robot: RobotConfig,
    *,
    position: Vec3 = (0.0, 0.0, 0.0),
    visual: bool = False,
) -> BuiltRobot:
    """Create the creature standing in its rest pose with ONE createMultiBody call.

    `position` is the floor point under the centre block; the height comes from the geometry.
    Visual shapes are made only when asked (rendering), since physics never needs them.
    """
    geo = geometry(robot)
    half = [geo.block_size / 2.0] * 3
    block = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    centre = p.createCollisionShape(
        p.GEOM_BOX,
        halfExtents=half,
        collisionFrameOrientation=geo.base_twist,
        physicsClientId=client,
    )
    visuals = {role: -1 for role in _BLOCK_COLOURS}
    if visual:
        for role, colour in _BLOCK_COLOURS.items():
            visuals[role] = p.createVisualShape(
                p.GEOM_BOX,
                halfExtents=half,
                rgbaColor=colour,
                visualFrameOrientation=geo.base_twist if role == "centre" else _IDENTITY,
                physicsClientId=client,
            )
    n = geo.joint_count
    self_collide = robot.self_collision != "none"
    flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
    body = p.createMultiBody(
        baseMass=geo.block_mass,
        baseCollisionShapeIndex=centre,
        baseVisualShapeIndex=visuals["centre"],
        basePosition=(position[0], position[1], position[2] + geo.base_height),
        baseOrientation=_IDENTITY,
        linkMasses=[geo.block_mass] * n,
        linkCollisionShapeIndices=[block] * n,
        linkVisualShapeIndices=[visuals[role] for role in geo.link_roles],
        linkPositions=geo.link_positions,
        linkOrientations=[_IDENTITY] * n,
        linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
        linkInertialFrameOrientations=[_IDENTITY] * n,
        linkParentIndices=geo.link_parents,
        linkJointTypes=[p.JOINT_REVOLUTE] * n,
        linkJointAxis=geo.link_axes,
        flags=flags if self_collide else 0,
        physicsClientId=client,
    )
    if robot.self_collision == "legs":
        _filter_self_collision(client, body, geo)
    limit = robot.joint_limit
    for link in range(-1, n):
        p.changeDynamics(
            body,
            link,
            lateralFriction=robot.lateral_friction,
            spinningFriction=robot.spinning_friction,
            restitution=0.0,
            physicsClientId=client,
        )
    for joint in range(n):
        # createMultiBody takes no joint limits; changeDynamics adds the limit constraint.
        # No maxJointVelocity: Bullet clamps velocities after the solve, which feeds energy
        # into contacts (creatures jumped a metre high); the runner limits the servo targets.
        p.changeDynamics(
            body,
            joint,
            jointLowerLimit=-limit,
            jointUpperLimit=limit,
            jointDamping=robot.joint_damping,
            physicsClientId=client,
        )
        p.resetJointState(body, joint, geo.rest_angles[joint], physicsClientId=client)
    return BuiltRobot(body=body, client=client, geometry=geo)
