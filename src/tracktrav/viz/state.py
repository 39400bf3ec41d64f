"""Pictures of one assessed state: a 3D render of the robot on the terrain (the paper's Fig. 8/10,
contacts as red dots, the support polygon and the centre of mass), a top view, and the speed curve
of Algorithm 1 (the paper's Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import require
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
    """World-frame polygons of every collision shape at the assessed pose, one list per shape."""
    poses = body_poses(robot, assessment.bogie_angles, assessment.flipper_angles)
    R = matrix_from_rpy(assessment.roll, assessment.pitch, assessment.yaw)
    t = np.array([assessment.x, assessment.y, assessment.z])
    shapes = []
    for p in collision_primitives(robot):
        Rb, pb = poses[p.body]
        shapes.append([(face @ Rb.T + pb) @ R.T + t for face in _primitive_faces(p)])
    return shapes


def _outline_xy(faces: list[np.ndarray]) -> np.ndarray:
    """Closed outline (V, 2) of a shape seen from above."""
    from scipy.spatial import ConvexHull

    pts = np.vstack(faces)[:, :2]
    hull = pts[ConvexHull(pts).vertices]
    return np.vstack([hull, hull[:1]])


def render_state(terrain, robot, assessment, path, *, title: str | None = None) -> Path:
    """Write a PNG: 3D view, top view and the convergence curve of ``assessment``."""
    require("matplotlib", "viz")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    a = assessment
    half = robot.reach + 0.1
    patch = terrain.crop(a.x, a.y, half)
    xs, ys = patch.xy_grid()
    fig = plt.figure(figsize=(15, 5.2))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.plot_surface(xs, ys, patch.heights, cmap="terrain", linewidth=0, antialiased=True, alpha=0.55,
                    rcount=60, ccount=60)
    shapes = robot_polygons(robot, a)
    ax.add_collection3d(Poly3DCollection([f for faces in shapes for f in faces], facecolor=(0.35, 0.45, 0.7, 0.6),
                                         edgecolor=(0.1, 0.1, 0.2, 0.1), linewidth=0.1))
    if len(a.contacts):
        ax.scatter(*a.contacts.T, color="red", s=12, depthshade=False, label="contacts")
    if len(a.support_polygon):
        loop = np.vstack([a.support_polygon, a.support_polygon[:1]])
        ax.plot(*loop.T, color="darkred", linewidth=1.2)
    ax.scatter(*a.com, color="black", s=30, depthshade=False, label="centre of mass")
    z_lo = float(np.nanmin(patch.heights))
    z_hi = max(float(np.nanmax(patch.heights)), float(max(f[:, 2].max() for faces in shapes for f in faces)))
    z_span = max(z_hi - z_lo, 0.6 * half)  # keep the 3D box readable on flat ground
    ax.set_zlim(z_lo, z_lo + z_span)
    ax.set_box_aspect((2 * half, 2 * half, z_span))
    ax.set_xlabel("x m"), ax.set_ylabel("y m"), ax.set_zlabel("z m")
    ax.view_init(elev=22, azim=np.degrees(a.yaw) - 120)
    ax.set_title(title or f"{robot.name} ({a.method})")

    top = fig.add_subplot(1, 3, 2)
    extent = (xs.min(), xs.max(), ys.min(), ys.max())
    img = top.imshow(patch.heights, origin="lower", extent=extent, cmap="terrain")
    fig.colorbar(img, ax=top, shrink=0.8, label="height m")
    for faces in shapes:
        outline = _outline_xy(faces)
        top.fill(outline[:, 0], outline[:, 1], color=(0.2, 0.3, 0.6, 0.25), edgecolor=(0.1, 0.1, 0.3, 0.8),
                 linewidth=0.6)
    if len(a.support_polygon):
        top.plot(*np.vstack([a.support_polygon, a.support_polygon[:1]])[:, :2].T, color="darkred", label="support polygon")
    if len(a.contacts):
        top.scatter(a.contacts[:, 0], a.contacts[:, 1], color="red", s=8, label="contacts")
    top.scatter([a.com[0]], [a.com[1]], color="black", s=25, label="centre of mass")
    top.set_aspect("equal"), top.set_xlabel("x m"), top.set_ylabel("y m")
    top.legend(loc="lower left", fontsize=7)
    top.set_title(f"G {a.G:.3f} m   O {a.O:.4f}   A {a.A:.3f}\nroll {np.degrees(a.roll):.1f}  "
                  f"pitch {np.degrees(a.pitch):.1f}  flippers {' '.join(f'{np.degrees(v):.0f}' for v in a.flipper_angles)} deg",
                  fontsize=9)

    curve = fig.add_subplot(1, 3, 3)
    h = a.speed_history
    if len(h):
        t = np.arange(1, len(h) + 1)
        curve.semilogy(t, np.maximum(h[:, 0], 1e-6), label="linear speed m/s")
        curve.semilogy(t, np.maximum(h[:, 1], 1e-6), label="angular speed rad/s")
        curve.axhline(0.0025, color="gray", linestyle="--", linewidth=0.8, label="rest threshold")
        curve.set_xlabel("step"), curve.legend(fontsize=8)
        curve.set_title(f"Algorithm 1: {'converged' if a.converged else 'NOT converged'} in {a.steps} steps", fontsize=9)
    else:
        curve.text(0.5, 0.5, "no dynamics (quasi-static)", ha="center", va="center")
        curve.set_axis_off()
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
