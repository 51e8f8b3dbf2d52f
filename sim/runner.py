"""One episode in a fresh PyBullet world: joint targets in, measurements out."""

from __future__ import annotations

import math
import time
from types import TracebackType

import numpy as np
import pybullet as p

from body.legs import JOINTS, SEGMENTS
from sim.arena import BuiltArena, build_arena
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig
from sim.control import configure_world, servo_targets, validate_targets
from sim.exceptions import SimError
from sim.fitness import TERMS, quat_rotate, score
from sim.result import EpisodeResult, Recording
from sim.robot import BuiltRobot, build_robot

# configure_world, servo_targets and validate_targets live in sim.control; re-exported.
__all__ = [
    "Episode",
    "configure_world",
    "run_episode",
    "servo_targets",
    "validate_targets",
]


class Episode:
    """A live episode: stepped one control step at a time, or run to the end.

    Owns its client: close() (or leaving a `with` block) disconnects it. Two episodes may be
    alive at once; nothing is shared between them.
    """

    def __init__(
        self,
        targets: object,
        *,
        robot: RobotConfig,
        task: TaskConfig,
        sim: SimConfig,
        arena: ArenaConfig | None = None,
        record: bool = False,
    ) -> None:
        self.targets = validate_targets(targets, sim)
        self.robot, self.task, self.sim = robot, task, sim
        self.record = record
        self._started = time.perf_counter()
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise SimError("PyBullet refused a new DIRECT client (too many alive?)")
        try:
            configure_world(self.client, sim)
            self.arena: BuiltArena = build_arena(self.client, arena or ArenaConfig())
            self.creature: BuiltRobot = build_robot(self.client, robot)
            self._setup_motors()
        except BaseException:
            self.close()
            raise
        self.body = self.creature.body
        self.step_index = 0
        self.status = "ok"
        self.reason: str | None = None
        self._base: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
        self._tips: list[tuple[tuple[tuple[float, ...], ...], ...]] = []
        self._joints: list[list[float]] = []
        self._blocks: list[list[tuple[float, ...]]] = []
        self._sample()

    # -- set-up -----------------------------------------------------------------------------

    def _setup_motors(self) -> None:
        robot, geo, c = self.robot, self.creature.geometry, self.client
        body = self.creature.body
        scale = 1.0 / self.sim.substeps  # see configure_world
        active = [leg * SEGMENTS + s for leg in self.task.active_legs for s in range(SEGMENTS)]
        inactive = [col for col in range(JOINTS) if col not in active]
        # Held joints: the torso at 0 by its weaker motors (a damper, thesis 2.3), inactive
        # legs at the rest pose. Motor targets persist, so these are set once.
        held = list(geo.torso_joints) + [geo.leg_joints[col] for col in inactive]
        held_targets = [0.0] * len(geo.torso_joints) + [
            geo.rest_angles[geo.leg_joints[col]] for col in inactive
        ]
        held_forces = [robot.torso_motor_force * scale] * len(geo.torso_joints) + [
            robot.motor_force * scale
        ] * len(inactive)
        p.setJointMotorControlArray(
            body,
            held,
            p.POSITION_CONTROL,
            targetPositions=held_targets,
            forces=held_forces,
            positionGains=[robot.position_gain] * len(held),
            velocityGains=[robot.velocity_gain] * len(held),
            physicsClientId=c,
        )
        self._joint_ids = [geo.leg_joints[col] for col in active]
        start = np.array([geo.rest_angles[j] for j in self._joint_ids])
        self._rows = servo_targets(self.targets[:, active], start, robot, self.sim).tolist()
        self._forces = [robot.motor_force * scale] * len(active)
        self._kp = [robot.position_gain] * len(active)
        self._kd = [robot.velocity_gain] * len(active)
        self._tip_links = [geo.tip_links[leg] for leg in self.task.active_legs[:2]]
        self._read_tips = self.task.kind in ("reach", "touch")
        self._all_links = list(range(geo.joint_count))

    # -- stepping ---------------------------------------------------------------------------

    def _sample(self) -> None:
        body, c = self.body, self.client
        self._base.append(p.getBasePositionAndOrientation(body, physicsClientId=c))
        if self._read_tips:
            # computeForwardKinematics: the cached link poses lag the joints by a sub-step.
            states = p.getLinkStates(
                body, self._tip_links, computeForwardKinematics=1, physicsClientId=c
            )
            self._tips.append(tuple((s[0], s[1]) for s in states))
        if self.record:
            joints = p.getJointStates(body, self._all_links, physicsClientId=c)
            self._joints.append([s[0] for s in joints])
            links = p.getLinkStates(
                body, self._all_links, computeForwardKinematics=1, physicsClientId=c
            )
            base = self._base[-1]
            self._blocks.append([base[0] + base[1]] + [s[0] + s[1] for s in links])

    @property
    def done(self) -> bool:
        return self.status != "ok" or self.step_index >= len(self._rows)

    def step(self) -> bool:
        """Advance one control step; False once the episode has ended (or was unstable)."""
        self._advance(1)
        return not self.done

    def _advance(self, count: int) -> None:
        """Up to `count` control steps: one motor command and one physics step each, then
        only the reads the fitness needs. Lookups are hoisted: this is the hot loop."""
        c, body, joints = self.client, self.body, self._joint_ids
        forces, kp, kd, rows = self._forces, self._kp, self._kd, self._rows
        command, step, control = p.setJointMotorControlArray, p.stepSimulation, p.POSITION_CONTROL
        read_base, base = p.getBasePositionAndOrientation, self._base
        plain = not (self._read_tips or self.record)
        every = self.sim.check_every
        k = self.step_index
        end = min(len(rows), k + count) if self.status == "ok" else k
        while k < end:
            command(
                body,
                joints,
                control,
                targetPositions=rows[k],
                forces=forces,
                positionGains=kp,
                velocityGains=kd,
                physicsClientId=c,
            )
            step(physicsClientId=c)
            k += 1
            if plain:
                base.append(read_base(body, physicsClientId=c))
            else:
                self._sample()
            if k % every == 0:
                self.step_index = k
                self._check(k - every)
                if self.status != "ok":
                    break
        self.step_index = k

    def _check(self, since: int) -> None:
        """Unstable physics ends the episode: NaN, through the floor, or exploding speed."""
        now = self._base[-1][0]
        if not math.isfinite(now[0] + now[1] + now[2]):
            self._fail(f"non-finite centre block position at step {self.step_index}")
        elif now[2] < -self.robot.block_size:
            self._fail(f"centre block fell through the floor (z = {now[2]:.3g} m)")
        else:
            then = self._base[since][0]
            seconds = (self.step_index - since) * self.sim.control_dt
            speed = math.dist(now, then) / seconds if seconds > 0 else 0.0
            if speed > self.sim.max_speed:
                self._fail(f"centre block moved at {speed:.3g} m/s (> {self.sim.max_speed})")

    def _fail(self, reason: str) -> None:
        self.status = "unstable"
        self.reason = reason

    def run(self) -> EpisodeResult:
        """Step to the end and return the result (the client stays open until close())."""
        self._advance(len(self._rows))
        return self.result()

    # -- results ----------------------------------------------------------------------------

    def result(self) -> EpisodeResult:
        """Score the steps run so far."""
        if self.status == "ok" and self.step_index % self.sim.check_every:
            self._check(self.step_index - self.step_index % self.sim.check_every)
        base = np.array([pos + orn for pos, orn in self._base], dtype=np.float64)
        finite = np.isfinite(base).all(axis=1)
        if not finite.all():
            if self.status == "ok":
                self._fail("non-finite centre block state")
            base = base[: max(int(np.argmin(finite)), 1)]
            if not np.isfinite(base).all():  # not even the start is finite
                base = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
        pos, orn = base[:, :3], base[:, 3:]
        tips = self._tip_positions(len(base)) if self._read_tips else None
        sim, task = self.sim, self.task
        terms = dict.fromkeys(TERMS, 0.0)
        measured = score(task, self.robot, sim, pos, orn, tips) if len(base) > 1 else None
        if measured is not None:
            terms = measured.terms
        if self.status != "ok":
            terms = dict.fromkeys(TERMS, 0.0)
            terms["unstable"] = sim.unstable_fitness
        fitness = float(sum(terms.values()))
        times = np.arange(len(base)) * sim.control_dt
        keep = _sample_rows(len(base), sim.trajectory_every)
        trajectory = np.column_stack([times, pos])[keep]
        tip_rows: list[list[float]] = []
        if tips is not None:
            tip_rows = np.column_stack([times, tips.reshape(len(tips), -1)])[keep].tolist()
        up_z = 1.0 - 2.0 * (orn[-1, 0] ** 2 + orn[-1, 1] ** 2)
        return EpisodeResult(
            status=self.status,
            fitness=fitness if math.isfinite(fitness) else sim.unstable_fitness,
            terms=terms,
            distance=measured.covered_along if measured else 0.0,
            distance_straight=measured.covered_straight if measured else 0.0,
            trajectory=trajectory.tolist(),
            tip_trajectory=tip_rows,
            mean_height=float(pos[1:, 2].mean()) if len(pos) > 1 else float(pos[0, 2]),
            flipped=bool(up_z < 0.0),
            steps=self.step_index,
            seconds=time.perf_counter() - self._started,
            reason=self.reason,
            task=task.kind,
            robot=self.robot.kind,
            best_time=(measured.best_step * sim.control_dt) if measured else 0.0,
            jump_shift=measured.jump_shift if measured else 0.0,
            recording=self._recording() if self.record else None,
        )

    def _tip_positions(self, rows: int) -> np.ndarray:
        raw = np.array(
            [[pos + orn for pos, orn in step] for step in self._tips[:rows]], dtype=np.float64
        )
        geo = self.creature.geometry
        offsets = np.array([geo.tip_offsets[leg] for leg in self.task.active_legs[:2]])
        tips = raw[..., :3] + quat_rotate(
            raw[..., 3:], np.broadcast_to(offsets, raw[..., :3].shape)
        )
        return np.asarray(np.nan_to_num(tips, nan=0.0, posinf=0.0, neginf=0.0), dtype=np.float64)

    def _recording(self) -> Recording:
        return Recording(
            dt=self.sim.control_dt,
            base=np.array([pos + orn for pos, orn in self._base], dtype=np.float64),
            joints=np.array(self._joints, dtype=np.float64),
            blocks=np.array(self._blocks, dtype=np.float64),
        )

    # -- lifetime ---------------------------------------------------------------------------

    def close(self) -> None:
        if getattr(self, "client", -1) >= 0 and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = -1

    def __enter__(self) -> Episode:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _sample_rows(rows: int, every: int) -> np.ndarray:
    keep = np.arange(0, rows, every)
    if rows and keep[-1] != rows - 1:
        keep = np.append(keep, rows - 1)
    return keep


def run_episode(
    targets: object,
    *,
    robot: RobotConfig,
    task: TaskConfig,
    sim: SimConfig,
    arena: ArenaConfig | None = None,
    record: bool = False,
) -> EpisodeResult:
    """Run one episode in a fresh DIRECT client, disconnected whatever happens.

    `targets` is [sim.steps, 12] joint angles (column leg * 3 + segment, legs FL FR BL BR).
    Raises TargetsError for a bad array; unstable physics gives status "unstable".
    """
    with Episode(targets, robot=robot, task=task, sim=sim, arena=arena, record=record) as ep:
        return ep.run()
