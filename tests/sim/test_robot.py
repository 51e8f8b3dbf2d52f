"""The creatures as PyBullet sees them: blocks, masses, hinges, limits, motors, mirroring."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from body.legs import LEGS
from sim.arena import build_arena
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig
from sim.robot import build_robot, geometry, link_frames
from sim.runner import Episode, configure_world
from tests.sim.conftest import rest_array


@pytest.fixture
def world():
    client = p.connect(p.DIRECT)
    configure_world(client, SimConfig())
    yield client
    p.disconnect(client)


@pytest.mark.parametrize("kind", ["crab", "lizard"])
def test_blocks_masses_and_hinges(world: int, kind: str) -> None:
    robot = RobotConfig(kind=kind)
    body = build_robot(world, robot).body
    joints = p.getNumJoints(body, physicsClientId=world)
    assert joints == 16  # one hinge per docking
    masses = [p.getDynamicsInfo(body, link, physicsClientId=world)[0] for link in range(-1, 16)]
    assert len(masses) == 17
    assert masses == pytest.approx([1.2] * 17)
    assert sum(masses) == pytest.approx(20.4)
    for j in range(joints):
        info = p.getJointInfo(body, j, physicsClientId=world)
        assert info[2] == p.JOINT_REVOLUTE
        assert info[16] == geometry(robot).link_parents[j] - 1  # our order is PyBullet's
    friction = p.getDynamicsInfo(body, 5, physicsClientId=world)[1]
    assert friction == pytest.approx(robot.lateral_friction)


def test_size_matches_the_thesis() -> None:
    robot = RobotConfig()
    geo = geometry(robot)
    pos, _ = link_frames(geo, np.zeros(16))
    b = robot.block_size
    span = pos[:, 1].max() - pos[:, 1].min() + b  # tip face to tip face, legs straight
    length = pos[:, 0].max() - pos[:, 0].min() + b
    assert span == pytest.approx(7 * b)  # about 0.88 m
    assert span == pytest.approx(0.878, abs=0.005)
    assert length == pytest.approx(5 * b)  # about 0.627 m


def test_hinges_stop_at_the_limit(world: int) -> None:
    """createMultiBody cannot carry limits into getJointInfo, so drive into them instead."""
    robot = RobotConfig(self_collision="none")  # so that no block stops another first
    p.setGravity(0, 0, 0, physicsClientId=world)
    body = build_robot(world, robot, position=(0.0, 0.0, 1.0)).body
    for sign in (1.0, -1.0):
        p.setJointMotorControlArray(
            body,
            list(range(16)),
            p.VELOCITY_CONTROL,
            targetVelocities=[sign * 3.0] * 16,
            forces=[5.0] * 16,
            physicsClientId=world,
        )
        for _ in range(150):
            p.stepSimulation(physicsClientId=world)
        angles = [s[0] for s in p.getJointStates(body, list(range(16)), physicsClientId=world)]
        assert angles == pytest.approx([sign * robot.joint_limit] * 16, abs=0.02)


def test_motor_forces_read_back() -> None:
    """A stalled leg motor gives exactly the configured force; the torso motor its own."""
    robot = RobotConfig(motor_force=150.0, torso_motor_force=30.0)
    sim = SimConfig(duration=1.0)
    targets = rest_array(robot, sim)
    targets[:, 0] = -1.5  # front-left leg pushed down into the floor
    with Episode(targets, robot=robot, task=TaskConfig(), sim=sim) as ep:
        pos, _ = p.getBasePositionAndOrientation(ep.body, physicsClientId=ep.client)
        p.createConstraint(
            ep.body,
            -1,
            -1,
            -1,
            p.JOINT_FIXED,
            [0, 0, 0],
            [0, 0, 0],
            pos,
            physicsClientId=ep.client,
        )
        for _ in range(60):
            ep.step()
        geo = ep.creature.geometry
        leg = p.getJointState(ep.body, geo.leg_joints[0], physicsClientId=ep.client)[3]
        # PyBullet reports the per-call force; numSubSteps applies it in each sub-step.
        assert abs(leg) * sim.substeps == pytest.approx(robot.motor_force)
        torso = [
            abs(p.getJointState(ep.body, j, physicsClientId=ep.client)[3]) * sim.substeps
            for j in geo.torso_joints
        ]
        assert max(torso) <= robot.torso_motor_force + 1e-6


@pytest.mark.parametrize("kind", ["crab", "lizard"])
def test_right_legs_mirror_left_legs(world: int, kind: str) -> None:
    robot = RobotConfig(kind=kind)
    body = build_robot(world, robot).body
    geo = geometry(robot)
    angles = (0.4, -0.7, 0.9)
    for leg in range(LEGS):
        for s, a in enumerate(angles):
            p.resetJointState(body, geo.leg_joints[leg * 3 + s], a, physicsClientId=world)
    base = np.array(p.getBasePositionAndOrientation(body, physicsClientId=world)[0])
    tips = [
        np.array(p.getLinkState(body, geo.tip_links[leg], physicsClientId=world)[0]) - base
        for leg in range(LEGS)
    ]
    mirror = np.array([1.0, -1.0, 1.0])
    assert tips[1] == pytest.approx(tips[0] * mirror, abs=1e-6)  # FR mirrors FL
    assert tips[3] == pytest.approx(tips[2] * mirror, abs=1e-6)  # BR mirrors BL


def test_first_segment_lifts_the_crab_and_swings_the_lizard(world: int) -> None:
    moved = {}
    for kind in ("crab", "lizard"):
        robot = RobotConfig(kind=kind)
        geo = geometry(robot)
        angles = np.zeros(16)
        before, _ = link_frames(geo, angles)
        angles[geo.leg_joints[0]] = 0.5
        after, _ = link_frames(geo, angles)
        moved[kind] = after[geo.tip_links[0] + 1] - before[geo.tip_links[0] + 1]
    assert moved["crab"][2] > 0.1 and abs(moved["crab"][0]) < 1e-9  # up, not forward
    assert moved["lizard"][0] > 0.1 and abs(moved["lizard"][2]) < 1e-9  # forward, not up


def test_centre_block_is_the_twisted_base(world: int) -> None:
    robot = RobotConfig()
    body = build_robot(world, robot).body
    shape = p.getCollisionShapeData(body, -1, physicsClientId=world)[0]
    twist = p.getEulerFromQuaternion(shape[6])
    assert twist[0] == pytest.approx(robot.torso_twist)
    # the base frame itself is level, so its pose reads as the body's heading
    orn = p.getBasePositionAndOrientation(body, physicsClientId=world)[1]
    assert orn == pytest.approx((0, 0, 0, 1))


def test_geometry_is_cached_per_config() -> None:
    assert geometry(RobotConfig()) is geometry(RobotConfig())
    assert geometry(RobotConfig(kind="lizard")) is not geometry(RobotConfig())
    assert math.isclose(geometry(RobotConfig()).base_height, RobotConfig().block_size, rel_tol=0.05)


def test_arena_walls(world: int) -> None:
    arena = ArenaConfig()
    built = build_arena(world, arena)
    assert built.walls >= 0
    lo, hi = p.getAABB(built.walls, -1, physicsClientId=world)
    assert hi[0] == pytest.approx(arena.half_size + arena.wall_thickness, abs=0.05)
    assert hi[2] == pytest.approx(arena.wall_height, abs=0.05)
    none = build_arena(world, ArenaConfig(wall_height=0.0))
    assert none.walls == -1


@pytest.mark.parametrize("mode", ["legs", "all", "none"])
def test_outer_leg_segments_collide_with_each_other(world: int, mode: str) -> None:
    """Lizard legs of one side swung toward each other meet (or pass, with "none")."""
    robot = RobotConfig(kind="lizard", self_collision=mode)
    body = build_robot(world, robot, position=(0.0, 0.0, 1.0)).body
    geo = geometry(robot)
    p.setGravity(0, 0, 0, physicsClientId=world)
    front, back = geo.leg_joints[0], geo.leg_joints[6]  # FL and BL first segments
    p.setJointMotorControlArray(
        body,
        [front, back],
        p.POSITION_CONTROL,
        targetPositions=[-1.2, 1.2],
        forces=[50.0, 50.0],
        physicsClientId=world,
    )
    for _ in range(100):
        p.stepSimulation(physicsClientId=world)
    contacts = p.getContactPoints(body, body, physicsClientId=world)
    outer = {geo.leg_joints[s] for s in (1, 2, 7, 8)}
    touching = [c for c in contacts if c[3] in outer and c[4] in outer]
    assert bool(touching) == (mode != "none")


@pytest.mark.parametrize(
    "fields", [{"torso_blocks": 4}, {"leg_inset": 2}, {"torso_blocks": 3, "leg_inset": 1}]
)
def test_unbuildable_robots_are_refused(fields: dict) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        RobotConfig(**fields)


def test_a_longer_torso_still_builds_with_legs_inset(world: int) -> None:
    robot = RobotConfig(torso_blocks=7, leg_inset=1)
    geo = geometry(robot)
    assert geo.block_count == 19 and len(geo.leg_joints) == 12
    body = build_robot(world, robot).body
    parents = [p.getJointInfo(body, j, physicsClientId=world)[16] for j in range(18)]
    assert parents == [parent - 1 for parent in geo.link_parents]
    pos, _ = link_frames(geo, np.zeros(geo.joint_count))
    b = robot.block_size
    assert pos[geo.tip_links[0] + 1][0] == pytest.approx(2 * b)  # front legs on block 1
