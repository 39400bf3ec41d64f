"""Random terrain patches for mobility learning: feature ranges, samplers and the patch generator.

A sample is a point of the feature space (slope, roughness, heading relative to the slope
direction, correlation length) plus a random slope direction (aspect) and a noise seed. Sample
``i`` of seed ``s`` is the same whatever the sample count, chunking or engine, so a run can be
resumed or extended and two engines give the same dataset.

The patch itself is `tracktrav.terrain.generators.rough` (exact roughness about an exact plane);
its realised features are measured back by `tracktrav.learn.window.window_features`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import check_finite_float, check_positive
from ..errors import InputError
from ..terrain.dem import Terrain
from ..terrain.generators import rough

SAMPLERS = ("sobol", "halton", "uniform")

#: Steepest best-fit plane a patch may hold, radians. Beyond 60 degrees no tracked robot can rest
#: on the plane and the generated patch (tan(60) = 1.7 m of rise per metre) is a wall, not a slope.
SLOPE_LIMIT = math.radians(60.0)


def roughness_limit(reach: float) -> float:
    """Largest roughness (metres) a patch for a robot of this ``reach`` (metres) can hold.

    Half the robot's reach: beyond it the +/- 3 sigma height spread of the patch exceeds the
    robot's own footprint and the patch stops being ground the robot stands on (a field of
    pillars and pits that a DEM at the robot's scale cannot represent as terrain).
    """
    return 0.5 * float(reach)


@dataclass(frozen=True)
class FeatureRanges:
    """The box of terrain features sampled, SI units (radians, metres).

    Attributes
    ----------
    slope : (low, high), radians, inclination of the best-fit plane. Paper: 0 to 25 degrees.
    roughness : (low, high), metres, std of heights about the best-fit plane. Paper: 0 to 0.20 m.
    correlation_length : (low, high), metres, std of the Gaussian smoothing kernel of the noise.
    The heading relative to the slope direction always spans [-pi, pi).
    """

    slope: tuple[float, float] = (0.0, math.radians(25.0))
    roughness: tuple[float, float] = (0.0, 0.20)
    correlation_length: tuple[float, float] = (0.05, 0.30)

    def to_dict(self) -> dict:
        """JSON form: degrees for slope (``slope_deg``), metres otherwise."""
        return {"slope_deg": [math.degrees(v) for v in self.slope], "roughness": list(self.roughness),
                "correlation_length": list(self.correlation_length)}

    @classmethod
    def from_dict(cls, data: dict) -> "FeatureRanges":
        """Inverse of `to_dict`."""
        try:
            return cls(slope=tuple(math.radians(float(v)) for v in data["slope_deg"]),
                       roughness=tuple(float(v) for v in data["roughness"]),
                       correlation_length=tuple(float(v) for v in data["correlation_length"]))
        except (KeyError, TypeError, ValueError):
            raise InputError(f"feature ranges must hold slope_deg, roughness and correlation_length "
                             f"pairs, got {data!r}") from None


def _check_pair(pair, name: str, unit_scale: float = 1.0, unit: str = "m") -> tuple[float, float]:
    try:
        low, high = pair
    except (TypeError, ValueError):
        raise InputError(f"{name} range must be a pair (low, high), got {pair!r}") from None
    low, high = check_finite_float(low, f"{name} low"), check_finite_float(high, f"{name} high")
    if low < 0 or high < low:
        raise InputError(f"{name} range must satisfy 0 <= low <= high, got "
                         f"({low * unit_scale:g}, {high * unit_scale:g}) {unit}")
    return low, high


def check_ranges(ranges: FeatureRanges, reach: float) -> FeatureRanges:
    """Validate ``ranges`` against what a patch for a robot of ``reach`` metres can hold.

    Raises
    ------
    InputError
        A range that is not (low <= high), a slope of 60 degrees or more (`SLOPE_LIMIT`), a
        roughness above `roughness_limit` (half the reach), or a correlation length above the reach.
    """
    if not isinstance(ranges, FeatureRanges):
        raise InputError(f"ranges must be a FeatureRanges, got {type(ranges).__name__}")
    reach = check_positive(reach, "reach")
    slope = _check_pair(ranges.slope, "slope", 180 / math.pi, "degrees")
    if slope[1] >= SLOPE_LIMIT:
        raise InputError(f"slope range up to {math.degrees(slope[1]):g} degrees is more than a patch can hold: "
                         f"the maximum slope must be < {math.degrees(SLOPE_LIMIT):g} degrees")
    roughness = _check_pair(ranges.roughness, "roughness")
    limit = roughness_limit(reach)
    if roughness[1] > limit:
        raise InputError(f"roughness range up to {roughness[1]:g} m is more than a patch can hold for this robot: "
                         f"the maximum roughness must be <= {limit:.3g} m (half the robot's reach)")
    corr = _check_pair(ranges.correlation_length, "correlation_length")
    if corr[1] > reach:
        raise InputError(f"correlation_length range up to {corr[1]:g} m is more than a patch can hold: "
                         f"it must be <= {reach:.3g} m (the robot's reach)")
    return FeatureRanges(slope, roughness, corr)


@dataclass(frozen=True)
class SampleSpec:
    """One sample of the feature space (radians, metres).

    heading is relative to the slope direction (0 = facing straight up the slope); the absolute
    yaw of the robot is ``aspect + heading``. ``noise_seed`` seeds the roughness noise.
    """

    index: int
    slope: float
    roughness: float
    heading: float
    correlation_length: float
    aspect: float
    noise_seed: int


def _unit_points(indices: np.ndarray, sampler: str, seed: int) -> np.ndarray:
    """Points in [0, 1)^4 for the sample ``indices``; the same index always gives the same point."""
    n = int(indices.max()) + 1 if len(indices) else 0
    if sampler == "uniform":
        return np.array([np.random.default_rng([seed, int(i), 1]).random(4) for i in indices]).reshape(-1, 4)
    from scipy.stats import qmc

    if sampler == "sobol":
        m = max(1, int(math.ceil(math.log2(max(n, 2)))))
        points = qmc.Sobol(d=4, scramble=True, seed=seed).random_base2(m)
    else:
        points = qmc.Halton(d=4, scramble=True, seed=seed).random(max(n, 1))
    return points[indices]


def sample_specs(indices, ranges: FeatureRanges, *, sampler: str = "sobol", seed: int = 0) -> list[SampleSpec]:
    """The `SampleSpec` of each sample index.

    Parameters
    ----------
    indices : array_like of int, shape (n,)
        Sample indices (>= 0).
    ranges : FeatureRanges
    sampler : ``"sobol"`` (scrambled, default), ``"halton"`` (scrambled) or ``"uniform"``
        How (slope, roughness, heading, correlation length) fill the box.
    seed : int
        The run's seed; aspect and noise seeds come from ``(seed, index)``.
    """
    if sampler not in SAMPLERS:
        raise InputError(f"unknown sampler {sampler!r}; expected one of {', '.join(SAMPLERS)}")
    indices = np.asarray(indices, dtype=np.int64).reshape(-1)
    if len(indices) and indices.min() < 0:
        raise InputError(f"sample indices must be >= 0, got {int(indices.min())}")
    u = _unit_points(indices, sampler, int(seed))
    (s0, s1), (r0, r1), (c0, c1) = ranges.slope, ranges.roughness, ranges.correlation_length
    specs = []
    for k, i in enumerate(indices):
        rng = np.random.default_rng([int(seed), int(i), 2])
        aspect = float(rng.uniform(-math.pi, math.pi))
        noise_seed = int(rng.integers(0, 2**63 - 1))
        specs.append(SampleSpec(index=int(i), slope=float(s0 + u[k, 0] * (s1 - s0)),
                                roughness=float(r0 + u[k, 1] * (r1 - r0)),
                                heading=float(-math.pi + u[k, 2] * 2 * math.pi),
                                correlation_length=float(c0 + u[k, 3] * (c1 - c0)),
                                aspect=aspect, noise_seed=noise_seed))
    return specs


def patch_half_size(reach: float, margin: float, resolution: float) -> float:
    """Half side (metres) of the square patch: the robot's reach plus ``margin``, plus one cell."""
    cells = int(math.ceil((float(reach) + float(margin)) / float(resolution) - 1e-9)) + 1
    return cells * float(resolution)


def make_patch(spec: SampleSpec, half_size: float, resolution: float = 0.05) -> Terrain:
    """The square patch of ``2 * half_size`` metres centred on the origin for one sample."""
    return rough(2 * half_size, resolution, roughness=spec.roughness, correlation_length=spec.correlation_length,
                 slope=spec.slope, aspect=spec.aspect, rng=np.random.default_rng(spec.noise_seed))
