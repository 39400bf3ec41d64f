"""The robot's surface at an assessed configuration, as world-frame polygons, for the pictures
drawn without MuJoCo's renderer (the matplotlib fallback and the interactive viewer)."""

from __future__ import annotations

import numpy as np

from ..robot.geometry import Primitive, body_poses, collision_primitives
from ..transforms import matrix_from_rpy


def _primitive_faces(p: Primitive) -> list[np.ndarray]:
    """Polygons (each (V, 3), body frame) of one collision primitive's surface."""
    from scipy.spatial import ConvexHull

    if p.kind == "box":
        hx, hy, hz = p.size
        corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        verts = corners + np.asarray(p.pos)
    elif p.kind == "cylinder":
        r, hw = p.size
        a = np.linspace(0, 2 * np.pi, 20, endpoint=False)
        ring = np.column_stack([r * np.cos(a), np.zeros_like(a), r * np.sin(a)])
        verts = np.vstack([ring + [0, -hw, 0], ring + [0, hw, 0]]) + np.asarray(p.pos)
    else:
        verts = np.asarray(p.vertices) + np.asarray(p.pos)
    hull = ConvexHull(verts)
    return [verts[s] for s in hull.simplices]


def robot_polygons(robot, assessment) -> list[list[np.ndarray]]:
    """World-frame triangles (each (3, 3), m) of every collision shape, one list per shape in the
    order of `collision_primitives`, at a configuration: anything with x, y, z, roll, pitch, yaw,
    bogie_angles and flipper_angles (an `Assessment`, a `tracktrav.physics.Snapshot`)."""
    poses = body_poses(robot, assessment.bogie_angles, assessment.flipper_angles)
    R = matrix_from_rpy(assessment.roll, assessment.pitch, assessment.yaw)
    t = np.array([assessment.x, assessment.y, assessment.z])
    shapes = []
    for p in collision_primitives(robot):
        Rb, pb = poses[p.body]
        shapes.append([(face @ Rb.T + pb) @ R.T + t for face in _primitive_faces(p)])
    return shapes
