"""`AssessOptions`: every tunable of the stable-state pipeline, with the paper's values noted."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import math

from ._checks import check_weights
from .errors import InputError, quote

# Every option is bounded: past these the simulator is unstable (a 1 s step sends the robot through
# the terrain), the loops they drive do not end in reasonable time, or the memory they set explodes.
MAX_STEPS = 100_000
_RANGES = {
    "timestep": (1e-4, 0.02),
    "linear_tolerance": (1e-6, 1.0),
    "angular_tolerance": (1e-6, 1.0),
    "friction": (1e-3, 100.0),
    "drop_height": (0.0, 1.0),
    "patch_margin": (1e-3, 5.0),
    "clearance_spacing": (1e-3, 1.0),
    "flipper_tolerance": (1e-6, 0.5),
}
_WHY = {
    "timestep": "s; the paper uses 0.015; at 0.03 a robot on a step settled 12 degrees away from its 0.005 s "
                "state (bench/bench_timestep.py), and 1.0 let it fall through the terrain",
    "linear_tolerance": "m/s", "angular_tolerance": "rad/s", "friction": "Coulomb coefficient",
    "drop_height": "m", "patch_margin": "m", "clearance_spacing": "m; smaller multiplies the samples of G",
    "flipper_tolerance": "rad; the bisection of Algorithm 2 stops there",
}

CONTACT_MODES = ("noslip", "elliptic")  # physics/scene.py's CONTACT_MODES, named here without importing MuJoCo
#: where Algorithm 1 puts the robot down: "plane" (the paper's overlay: level with the best-fit plane
#: of the terrain under it, ``drop_height`` above its highest point) or "quasistatic" (the quasi-static
#: solver's rest pose; the plane overlay where that solve has no rest)
OVERLAYS = ("plane", "quasistatic")
#: what the quasi-static method does with a pose its contacts cannot hold (status "slides"):
#: "report" it, or hand it to the "physics" from the quasi-static pose
SLIDES = ("report", "physics")


@dataclass(frozen=True)
class AssessOptions:
    """Options of `tracktrav.assess`.

    Physics (Algorithm 1; the paper's values in section 4, ODE):

    timestep : s. Paper: 0.015. MuJoCo is stable with it for these robots (contact time constants
        are raised to 2 * timestep by MuJoCo's safety rule), so it is the default.
    linear_tolerance, angular_tolerance : m/s and rad/s below which the chassis counts as at rest.
        Paper: 0.0025 and 0.0025.
    rest_steps : consecutive steps both speeds must stay below the tolerances (the paper's
        "vanishes"; 1 reproduces its literal test). Default 3, so a robot passing through zero
        speed while rocking is not taken as at rest.
    max_steps : step cap; past it the result has converged = False.
    friction : Coulomb coefficient robot-terrain, or None (default) for the robot's own
        (`RobotModel.friction`, from its file: 0.75 for the presets, rubber on dry concrete).
        Both stabilisers use it: the physics scene's contacts and the quasi-static equilibrium
        test (a rest the contacts cannot hold is ``slides``). Paper: 50 (ODE), which holds a
        robot on any slope it can lie on; before issue 20 the default was 3 (holds TALOS on a
        70 deg plane).
    contact : MuJoCo's contact model (physics/scene.py, docs/physics-contact.md).
        ``"elliptic"`` (default): elliptic cones, impratio 3, as cheap as before; 96 % of the
        validation states come to rest within the step cap (92 % before), and planes rest within
        0.3 mm of the geometric height. ``"noslip"``: friction that holds, pyramidal cones and
        MuJoCo's no-slip pass; 99 % at rest, but a step costs 3-4 x more and the robot sinks
        0.5-0.7 mm into a plane (the quasi-static oracle's 0.5 mm). Above friction 3 pyramids
        get soft along the normal, so ``"noslip"`` uses the elliptic model there.
    drop_height : m, gap between the robot's lowest point and the terrain when it is overlaid.
    overlay : ``"plane"`` (default, the paper's overlay: level with the best-fit plane of the
        terrain under the robot, bogies at 0, ``drop_height`` above the terrain) or
        ``"quasistatic"`` (the quasi-static solver's rest pose, bogies included, touching the
        terrain: no drop; the plane overlay where that solve ends in no rest): a settle of about
        10 steps instead of 45-60 from a start that is almost at rest, rests within 0.5 deg of the
        default's at the 95th percentile (bench/bench_physics_levers.py, docs/physics-speed.md).
    overlay_roll : rad added to the overlay's roll (default 0), and to the quasi-static solve's
        start: a small change of the start, to measure how sensitive a rest is to it.
    perturb : k extra stable states (0-16, default 0) from starts rolled by +/-0.3, +/-0.6, ... deg
        more; `Assessment.spread` is then the largest roll or pitch difference between the rests.
    patch_margin : m of terrain simulated beyond the robot's reach.

    slides : what ``method="quasistatic"`` does with a pose its contacts cannot hold with the
        friction: ``"report"`` (default) returns status ``slides`` (not a rest: maps and the
        planner treat it as not traversable, at no extra cost); ``"physics"`` hands the state to
        the physics from the quasi-static pose (``overlay="quasistatic"``, about 3 ms a state)
        and returns the physics' answer, with ``handed_over`` True.

    Algorithm 2:

    flipper_tolerance : rad; after the first Delta-alpha step that collides, the contact angle is
        refined by bisection to this tolerance (None = the paper's plain Delta-alpha steps).

    Costs:

    clearance_spacing : m, spacing of the uniform samples of the robot's underside for G.
    weights : (o_r, o_p, o_y) of O, or None for the robot's own.
    """

    timestep: float = 0.015
    linear_tolerance: float = 0.0025
    angular_tolerance: float = 0.0025
    rest_steps: int = 3
    max_steps: int = 600
    friction: float | None = None
    drop_height: float = 0.005
    overlay: str = "plane"
    overlay_roll: float = 0.0
    perturb: int = 0
    patch_margin: float = 0.15
    flipper_tolerance: float | None = 0.0005
    clearance_spacing: float = 0.02
    weights: tuple[float, float, float] | None = None
    contact: str = "elliptic"
    slides: str = "report"

    def __post_init__(self):
        for name, (low, high) in _RANGES.items():
            value = getattr(self, name)
            if name in ("flipper_tolerance", "friction") and value is None:
                continue
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or not low <= value <= high:
                sign = "> 0" if low > 0 else ">= 0"
                raise InputError(f"option {name} must be a number {sign} in [{low:g}, {high:g}] ({_WHY[name]}), "
                                 f"got {quote(value)}")
        for name, high in (("rest_steps", 1_000), ("max_steps", MAX_STEPS)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise InputError(f"option {name} must be an integer in [1, {high}], got {quote(value)}")
        if isinstance(self.perturb, bool) or not isinstance(self.perturb, int) or not 0 <= self.perturb <= 16:
            raise InputError(f"option perturb must be an integer in [0, 16] (extra settles from changed starts), "
                             f"got {quote(self.perturb)}")
        if not isinstance(self.overlay_roll, (int, float)) or not abs(self.overlay_roll) <= 0.2:
            raise InputError(f"option overlay_roll must be a number of at most 0.2 rad in size, got {quote(self.overlay_roll)}")
        if self.overlay not in OVERLAYS:
            raise InputError(f"option overlay must be one of {', '.join(OVERLAYS)}, got {quote(self.overlay)}")
        if self.slides not in SLIDES:
            raise InputError(f"option slides must be one of {', '.join(SLIDES)}, got {quote(self.slides)}")
        if self.contact not in CONTACT_MODES:
            raise InputError(f"option contact must be one of {', '.join(CONTACT_MODES)}, got {quote(self.contact)}")
        if self.weights is not None:
            try:
                weights = check_weights(self.weights)
            except InputError as exc:
                raise InputError(f"option {exc}") from None
            object.__setattr__(self, "weights", weights)  # frozen: stored as the checked floats

    @classmethod
    def paper(cls, **overrides) -> "AssessOptions":
        """The paper's literal settings (friction 50, rest_steps 1, plain Delta-alpha steps;
        elliptic contacts, which are the ones that work at friction 50)."""
        return replace(cls(friction=50.0, rest_steps=1, flipper_tolerance=None, contact="elliptic"), **overrides)

    @classmethod
    def from_mapping(cls, values: dict | None) -> "AssessOptions":
        """Build from a dict, rejecting unknown keys by name."""
        values = dict(values or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise InputError(f"unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**values)


def check_options(options):
    """``options`` as `AssessOptions`: None gives the defaults, a dict its fields (unknown keys
    refused by name); anything else raises `InputError`."""
    if options is None:
        return AssessOptions()
    if isinstance(options, dict):
        return AssessOptions.from_mapping(options)
    if not isinstance(options, AssessOptions):
        raise InputError(f"options must be an AssessOptions or a dict of its fields, got {type(options).__name__}")
    return options


def friction_for(robot, options) -> float:
    """The Coulomb coefficient of one call: ``options.friction`` when set, else the robot's own
    (`tracktrav.robot.RobotModel.friction`); both were checked where they were made."""
    return float(options.friction if options.friction is not None else robot.friction)


def weights_for(robot, options) -> tuple[float, float, float]:
    """The weights (o_r, o_p, o_y) of O for one call: ``options.weights`` when set, else the robot's
    ``cost_weights`` (both checked by `check_weights`)."""
    return check_weights(options.weights if options.weights is not None else robot.cost_weights)
