"""Episode cost: the bare PyBullet loop against sim.runner.run_episode, interleaved.

Run: .venv/bin/python bench/sim.py [--rounds 5] [--episodes 3]

The bare loop makes only the PyBullet calls the runner makes (connect, build the world,
set the held motors, then per control step one setJointMotorControlArray, one
stepSimulation and one getBasePositionAndOrientation, disconnect), with its target rows
prepared outside the timing. The ratio runner/bare is what the runner's Python costs.
Episode times are CPU seconds of this process (time.process_time), so other work on a
shared machine does not land on one side of the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from sim.arena import build_arena  # noqa: E402
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig  # noqa: E402
from sim.reference import reference_targets  # noqa: E402
from sim.robot import build_robot, rest_targets  # noqa: E402
from sim.runner import configure_world, run_episode, servo_targets  # noqa: E402
from sim.tasks import task_by_name  # noqa: E402


def bare_episode(
    rows: list[list[float]], robot: RobotConfig, sim: SimConfig, arena: ArenaConfig
) -> None:
    client = p.connect(p.DIRECT)
    try:
        configure_world(client, sim)
        build_arena(client, arena)
        built = build_robot(client, robot)
        geo, body = built.geometry, built.body
        scale = 1.0 / sim.substeps
        torso = list(geo.torso_joints)
        p.setJointMotorControlArray(
            body,
            torso,
            p.POSITION_CONTROL,
            targetPositions=[0.0] * len(torso),
            forces=[robot.torso_motor_force * scale] * len(torso),
            positionGains=[robot.position_gain] * len(torso),
            velocityGains=[robot.velocity_gain] * len(torso),
            physicsClientId=client,
        )
        joints = list(geo.leg_joints)
        forces = [robot.motor_force * scale] * len(joints)
        kp = [robot.position_gain] * len(joints)
        kd = [robot.velocity_gain] * len(joints)
        for row in rows:
            p.setJointMotorControlArray(
                body,
                joints,
                p.POSITION_CONTROL,
                targetPositions=row,
                forces=forces,
                positionGains=kp,
                velocityGains=kd,
                physicsClientId=client,
            )
            p.stepSimulation(physicsClientId=client)
            p.getBasePositionAndOrientation(body, physicsClientId=client)
    finally:
        p.disconnect(client)


def fresh_world_ms(
    robot: RobotConfig, sim: SimConfig, arena: ArenaConfig, count: int
) -> tuple[float, float]:
    """Median (wall, CPU) milliseconds of connect + arena + creature + disconnect."""
    wall, cpu = [], []
    for _ in range(count):
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        client = p.connect(p.DIRECT)
        configure_world(client, sim)
        build_arena(client, arena)
        build_robot(client, robot)
        p.disconnect(client)
        wall.append(time.perf_counter() - start_wall)
        cpu.append(time.process_time() - start_cpu)
    return 1000.0 * statistics.median(wall), 1000.0 * statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=3, help="of each kind per round")
    args = parser.parse_args()

    robot, sim, arena = RobotConfig(kind="crab"), SimConfig(), ArenaConfig()
    task: TaskConfig = task_by_name("crab-walk")
    targets = reference_targets("crab", sim)
    geo_start = np.array(rest_targets(robot))
    rows = servo_targets(targets, geo_start, robot, sim).tolist()

    bare: list[float] = []
    full: list[float] = []
    for round_ in range(args.rounds):
        for i in range(args.episodes):
            # alternate which goes first, so a slow spell of the machine hits both alike
            order = ("bare", "full") if (round_ + i) % 2 == 0 else ("full", "bare")
            for kind in order:
                start = time.process_time()
                if kind == "bare":
                    bare_episode(rows, robot, sim, arena)
                    bare.append(time.process_time() - start)
                else:
                    run_episode(targets, robot=robot, task=task, sim=sim)
                    full.append(time.process_time() - start)

    # Medians: one slow episode should not decide the ratio.
    bare_rate = 1.0 / statistics.median(bare)
    full_rate = 1.0 / statistics.median(full)
    print(
        f"episode: crab reference gait, {sim.duration:g} s = {sim.steps} control steps x "
        f"{sim.substeps} sub-steps; {args.rounds} rounds x {args.episodes} episodes each"
    )
    print(
        f"bare pybullet loop : {bare_rate:6.3f} episodes/s  "
        f"(median {statistics.median(bare) * 1000:.0f} ms, min {min(bare) * 1000:.0f} ms)"
    )
    print(
        f"run_episode        : {full_rate:6.3f} episodes/s  "
        f"(median {statistics.median(full) * 1000:.0f} ms, min {min(full) * 1000:.0f} ms)"
    )
    # Each bare episode and the runner episode next to it ran under the same conditions;
    # the median of those paired ratios is the steadiest figure on a busy machine.
    paired = statistics.median(b / f for b, f in zip(bare, full, strict=True))
    print(
        f"ratio runner/bare  : {paired:6.3f}  (target >= 0.95; median of "
        f"{len(bare)} paired episodes; of the medians {full_rate / bare_rate:.3f}, "
        f"of the minima {min(bare) / min(full):.3f})"
    )
    wall_ms, cpu_ms = fresh_world_ms(robot, sim, arena, 30)
    print(
        f"fresh world        : {wall_ms:6.2f} ms wall, {cpu_ms:.2f} ms CPU "
        "(connect + arena + creature + disconnect, median of 30)"
    )


if __name__ == "__main__":
    main()
