"""What a picture of a stable state marks on top of the robot and the terrain, independent of how it
is drawn: the contact points (red spheres, as in the paper's Fig. 8 and 10), the tip-over axes
through them (the edges of the support polygon), each axis's normal to the centre of mass (Fig. 6),
the centre of mass and the gravity vector.

Both renderers (MuJoCo's OpenGL one and the matplotlib fallback) draw the same `Overlays`, so the
two pictures carry the same elements in the same colours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CONTACT_RGBA = (0.90, 0.05, 0.05, 1.0)
AXIS_RGBA = (1.00, 0.55, 0.00, 1.0)
NORMAL_RGBA = (0.10, 0.35, 0.95, 1.0)
COM_RGBA = (1.00, 0.85, 0.10, 1.0)
GRAVITY_RGBA = (0.10, 0.65, 0.20, 1.0)

LEGEND = (("contacts", CONTACT_RGBA), ("tip-over axes (support polygon)", AXIS_RGBA),
          ("axis normals to the CoM", NORMAL_RGBA), ("centre of mass", COM_RGBA), ("gravity", GRAVITY_RGBA))


@dataclass(frozen=True)
class Sphere:
    centre: np.ndarray  # (3,) world, m
    radius: float       # m
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Segment:
    start: np.ndarray  # (3,) world, m
    end: np.ndarray    # (3,) world, m
    width: float       # m
    rgba: tuple[float, float, float, float]
    arrow: bool = False


@dataclass(frozen=True)
class Overlays:
    spheres: tuple[Sphere, ...]
    segments: tuple[Segment, ...]


def axis_normals(polygon: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Feet of the tip-over axis normals: for each axis polygon[i] -> polygon[i+1], the point of the
    axis line nearest the centre of mass, shape (M, 3). The normal of the paper's eq. (3) runs from
    there to ``com``."""
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 3)
    if len(polygon) < 2:
        return np.zeros((0, 3))
    a = np.roll(polygon, -1, axis=0) - polygon
    t = np.einsum("ij,ij->i", np.asarray(com) - polygon, a) / np.maximum(np.einsum("ij,ij->i", a, a), 1e-12)
    return polygon + t[:, None] * a


def state_overlays(assessment, scale: float, ground: float | None = None) -> Overlays:
    """The marks of one assessed state.

    Parameters
    ----------
    assessment : `Assessment` (contacts, support_polygon, com are used).
    scale : m, a length of the robot's size (its reach): sets sphere radii and line widths.
    ground : m, terrain height under the centre of mass: the gravity vector ends there (its foot is
        the point that must lie inside the support polygon); None draws it ``0.45 * scale`` long.
    """
    contacts = np.asarray(assessment.contacts, dtype=float).reshape(-1, 3)
    polygon = np.asarray(assessment.support_polygon, dtype=float).reshape(-1, 3)
    com = np.asarray(assessment.com, dtype=float)
    width = 0.006 * scale
    spheres = [Sphere(p, 0.03 * scale, CONTACT_RGBA) for p in contacts]
    spheres.append(Sphere(com, 0.04 * scale, COM_RGBA))
    segments = []
    if len(polygon) >= 2:
        for p, q in zip(polygon, np.roll(polygon, -1, axis=0)):
            segments.append(Segment(p, q, width, AXIS_RGBA))
        for foot in axis_normals(polygon, com):
            segments.append(Segment(foot, com, 0.7 * width, NORMAL_RGBA))
    length = 0.45 * scale if ground is None or not np.isfinite(ground) else max(com[2] - ground, 0.1 * scale)
    segments.append(Segment(com, com - np.array([0.0, 0.0, length]), 1.6 * width, GRAVITY_RGBA, arrow=True))
    return Overlays(tuple(spheres), tuple(segments))
