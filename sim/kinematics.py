"""Forward kinematics of a creature's geometry in numpy: block frames and corners."""

from __future__ import annotations

import math

import numpy as np

from sim.geometry import Quat, RobotGeometry, Vec3

__all__ = ["axis_angle_quat", "block_corners", "link_frames", "rotation"]


def axis_angle_quat(axis: Vec3, angle: float) -> Quat:
    """The quaternion (x, y, z, w) of a turn by `angle` about the unit `axis`."""
    s = math.sin(angle / 2.0)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2.0))


def rotation(axis: Vec3, angle: float) -> np.ndarray:
    """The 3x3 matrix of a turn by `angle` about the unit `axis` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    matrix: np.ndarray = np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)
    return matrix


def link_frames(geo: RobotGeometry, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics in the base frame: (positions [links+1, 3], rotations [.., 3, 3])."""
    count = geo.block_count
    pos = np.zeros((count, 3))
    rot = np.zeros((count, 3, 3))
    rot[0] = np.eye(3)
    for j in range(geo.joint_count):
        parent = geo.link_parents[j]
        pos[j + 1] = pos[parent] + rot[parent] @ np.asarray(geo.link_positions[j])
        rot[j + 1] = rot[parent] @ rotation(geo.link_axes[j], float(angles[j]))
    return pos, rot


def block_corners(geo: RobotGeometry, angles: np.ndarray) -> np.ndarray:
    """The 8 corners of every block in the base frame, [blocks, 8, 3]."""
    pos, rot = link_frames(geo, angles)
    half = geo.block_size / 2.0
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    twist = rotation((1.0, 0.0, 0.0), 2.0 * math.atan2(geo.base_twist[0], geo.base_twist[3]))
    rot = rot.copy()
    rot[0] = rot[0] @ twist
    corners: np.ndarray = pos[:, None, :] + np.einsum("lij,cj->lci", rot, signs)
    return corners
