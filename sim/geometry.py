"""The creature's geometry as plain tuples: what the builder makes and kinematics reads."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Quat", "RobotGeometry", "Vec3"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class RobotGeometry:
    """Everything createMultiBody needs, plus what the runner reads, as plain tuples."""

    block_size: float
    block_mass: float
    base_twist: Quat  # orientation of the centre block's box in the base frame
    link_positions: tuple[Vec3, ...]  # joint (= link centre) in the parent's frame
    link_parents: tuple[int, ...]  # PyBullet convention: 0 is the base, i + 1 is link i
    link_axes: tuple[Vec3, ...]
    link_roles: tuple[str, ...]  # "torso", "leg" or "tip" (last leg segment)
    torso_joints: tuple[int, ...]
    leg_joints: tuple[int, ...]  # joint index of target column leg * SEGMENTS + segment
    tip_links: tuple[int, ...]  # the last segment of each leg, in LEG_NAMES order
    tip_offsets: tuple[Vec3, ...]  # the tip (outer face centre) in that link's frame
    rest_angles: tuple[float, ...]  # per joint index: torso 0, legs the rest pose
    base_height: float  # centre block height at which the rest pose just touches the floor

    @property
    def joint_count(self) -> int:
        return len(self.link_positions)

    @property
    def block_count(self) -> int:
        return self.joint_count + 1
