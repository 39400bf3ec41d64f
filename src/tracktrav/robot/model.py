"""`RobotModel`: frozen dataclasses describing an articulated tracked robot.

All lengths are metres, masses kilograms, angles radians, positions in the robot base frame
(x forward, y left, z up; docs/conventions.md). A robot has a chassis, main tracks (each either rigid on
the chassis or on a passive bogie hinged about the lateral axis) and any number of active
flippers hinged about the lateral axis at a pivot on the chassis or on a track.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from .._typing import PathLike
from ..errors import InputError

Vec3 = tuple[float, float, float]


def box_inertia(mass: float, size: Vec3) -> Vec3:
    """Principal moments (kg m^2) of a solid box of full extents ``size`` about its centre."""
    sx, sy, sz = size
    return (mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12)


@dataclass(frozen=True)
class Chassis:
    """The main body.

    Attributes
    ----------
    size : (3,) full extents of the collision box along x, y, z, metres.
    center : (3,) centre of the box in the base frame, metres.
    mass : kg.
    com : (3,) centre of mass in the base frame, metres.
    inertia : (3,) principal moments about the centre of mass (axes parallel to the base frame), kg m^2.
    mesh : optional path to a collision mesh replacing the box (its convex hull collides).
    """

    size: Vec3
    center: Vec3
    mass: float
    com: Vec3
    inertia: Vec3
    mesh: str | None = None


@dataclass(frozen=True)
class Bogie:
    """A passive hinge about the lateral (y) axis carrying a track.

    Attributes
    ----------
    pivot : (3,) hinge position in the base frame, metres.
    limits : (low, high) hinge range, radians; positive turns the track's front down.
    stiffness : spring towards 0, N m / rad (0 = free).
    damping : N m s / rad.
    """

    pivot: Vec3
    limits: tuple[float, float]
    stiffness: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True)
class Track:
    """A main track: two wheels of ``wheel_radius`` with axles ``length`` apart, ``width`` wide.

    Attributes
    ----------
    name : unique name.
    length : distance between the two wheel axles, metres.
    wheel_radius : metres.
    width : along y, metres.
    lateral_offset : y of the track's mid-plane in the base frame, metres.
    x_offset : x of the middle between the axles in the base frame, metres.
    axle_height : z of the axles in the base frame, metres.
    mass : kg (spread as a solid box of the track's extents).
    bogie : the passive hinge the track sits on, or None when rigid on the chassis.
    """

    name: str
    length: float
    wheel_radius: float
    width: float
    lateral_offset: float
    mass: float
    x_offset: float = 0.0
    axle_height: float = 0.0
    bogie: Bogie | None = None

    @property
    def extent(self) -> Vec3:
        """Full extents (x, y, z) of the track's bounding box, metres."""
        return (self.length + 2 * self.wheel_radius, self.width, 2 * self.wheel_radius)

    @property
    def center(self) -> Vec3:
        """Centre of the track in the base frame (at zero bogie angle), metres."""
        return (self.x_offset, self.lateral_offset, self.axle_height)


@dataclass(frozen=True)
class Flipper:
    """An active flipper: a tapered track from the pivot wheel to the tip wheel.

    Attributes
    ----------
    name : unique name.
    body : name of the body it hangs on: ``"chassis"`` or a track's name.
    pivot : (3,) hinge position in the base frame (at zero bogie angle), metres.
    direction : +1 when it points forward at alpha = 0, -1 when it points backward.
    length : pivot axle to tip axle, metres.
    radius_pivot, radius_tip : wheel radii at the pivot and the tip, metres.
    width : along y, metres.
    limits : (low, high) joint range, radians; positive alpha turns the tip down.
    start : angle at which Algorithm 1 holds it, radians.
    increment : rotation step of Algorithm 2, radians.
    mass : kg.
    """

    name: str
    body: str
    pivot: Vec3
    direction: int
    length: float
    radius_pivot: float
    radius_tip: float
    width: float
    limits: tuple[float, float]
    start: float
    increment: float
    mass: float


@dataclass(frozen=True)
class CostWeights:
    """Weights o_r, o_p, o_y of the orientation cost O (paper eq. 2)."""

    roll: float = 1.0
    pitch: float = 1.0
    yaw: float = 1.0


#: track-ground Coulomb coefficient of a robot file without ``friction``: rubber on dry concrete,
#: 0.75 (R. K. Noon, Engineering Analysis of Vehicular Accidents, CRC Press 1994; dry asphalt 0.65).
DEFAULT_FRICTION = 0.75


@dataclass(frozen=True)
class RobotModel:
    """A complete robot description (see the module docstring).

    Attributes
    ----------
    name : the robot's name.
    chassis, tracks, flippers : its parts.
    bogie_differential : when True, the two bogies are coupled by a differential so their angles
        are opposite (q_left = -q_right), as on TRADR/NIFTI; the chassis pitch then follows their mean.
    cost_weights : default weights of O.
    description, source : free text and where the model was loaded from.
    friction : Coulomb coefficient of the tracks (and flippers, chassis) on the ground, the one
        both stabilisers use unless `AssessOptions.friction` overrides it; `DEFAULT_FRICTION`
        where a robot file gives none.
    """

    name: str
    chassis: Chassis
    tracks: tuple[Track, ...]
    flippers: tuple[Flipper, ...] = ()
    bogie_differential: bool = False
    cost_weights: CostWeights = field(default_factory=CostWeights)
    description: str = ""
    source: str = ""
    friction: float = 0.75  # DEFAULT_FRICTION (a literal here: the field's default is read at class creation)

    @classmethod
    def load(cls, name_or_path: PathLike) -> "RobotModel":
        """Load a preset by name (``talos``, ``scout``) or a robot YAML file."""
        from .loading import load_robot

        return load_robot(name_or_path)

    @property
    def n_flippers(self) -> int:
        return len(self.flippers)

    @property
    def bogie_tracks(self) -> tuple[Track, ...]:
        """The tracks that sit on passive bogies, in file order."""
        return tuple(t for t in self.tracks if t.bogie is not None)

    @property
    def total_mass(self) -> float:
        """kg."""
        return self.chassis.mass + sum(t.mass for t in self.tracks) + sum(f.mass for f in self.flippers)

    @property
    def reach(self) -> float:
        """Horizontal radius around the base origin that any part can reach at any joint angle, metres."""
        corners = [np.hypot(abs(self.chassis.center[0]) + self.chassis.size[0] / 2,
                            abs(self.chassis.center[1]) + self.chassis.size[1] / 2)]
        for t in self.tracks:
            corners.append(np.hypot(abs(t.x_offset) + t.length / 2 + t.wheel_radius,
                                    abs(t.lateral_offset) + t.width / 2))
        for f in self.flippers:
            corners.append(np.hypot(abs(f.pivot[0]) + f.length + f.radius_tip, abs(f.pivot[1]) + f.width / 2))
        return float(max(corners))


def check_robot(robot):
    """Return ``robot`` if it is a `tracktrav.RobotModel`, else raise `InputError` naming its type."""
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a tracktrav RobotModel, got {type(robot).__name__}")
    return robot
