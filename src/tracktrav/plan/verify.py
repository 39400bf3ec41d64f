"""Re-assess every waypoint of a path with another stabiliser (physics) and say where the two disagree.

A waypoint *disagrees* when the two statuses differ (one is a ``rest``, the other not), or when
|roll| or |pitch| differ by more than ``angle_tol`` (default 5 deg, the validation's band for
well-defined rests), z by more than ``z_tol`` (0.05 m), A by more than ``a_tol`` (0.1) or G by more
than ``g_tol`` (0.05 m).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..status import Status
from .path import Path

#: default tolerances: degrees of roll and pitch, A, metres of G
ANGLE_TOL_DEG = 5.0
A_TOL = 0.1
G_TOL = 0.05
Z_TOL = 0.05


def verify_path(terrain, robot, path: Path, *, method: str = "physics", angle_tol_deg: float = ANGLE_TOL_DEG,
                a_tol: float = A_TOL, g_tol: float = G_TOL, z_tol: float = Z_TOL, workers: int | None = None,
                options=None) -> dict:
    """Re-assess ``path``'s waypoints with ``method`` and compare them with the plan's states.

    Returns
    -------
    dict (JSON-ready; also stored as ``path.verify``): ``method``, ``tolerance`` {angle_deg, z, A, G},
    ``waypoints`` (W), ``disagree`` (count), ``worst`` {A, G} of the re-assessed states (max; NaN-free),
    ``not_rest`` (waypoints the re-assessment does not find at rest) and ``disagreements``: one
    object per disagreeing waypoint with its index, s, both statuses and the differences
    ``droll_deg``, ``dpitch_deg``, ``dz``, ``dA``, ``dG`` and ``why``; ``largest`` {droll_deg,
    dpitch_deg, dz} over the waypoints both call a rest.
    """
    from ..pipeline import assess_many

    if not path.found:
        raise InputError("the path was not found: there is nothing to verify")
    for name, v in (("angle tolerance", angle_tol_deg), ("A tolerance", a_tol), ("G tolerance", g_tol),
                    ("z tolerance", z_tol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    b = assess_many(terrain, robot, path.states, method=method, options=options, workers=workers)
    d_roll = np.degrees(np.abs(np.angle(np.exp(1j * (b.roll - path.pose[:, 3])))))
    d_pitch = np.degrees(np.abs(b.pitch - path.pose[:, 4]))
    d_z = np.abs(b.z - path.pose[:, 2])
    d_a = np.abs(b.A - path.A)
    d_g = np.abs(b.G - path.G)
    rest_other = np.array([s == Status.REST for s in b.status]) & ~(b.A >= 1.0)
    rest_plan = np.array([s == Status.REST for s in path.status])
    items = []
    for w in range(len(path)):
        why = []
        if rest_other[w] != rest_plan[w]:
            why.append(f"status {path.status[w]} vs {b.status[w]}")
        for name, value, tol in (("roll", d_roll[w], angle_tol_deg), ("pitch", d_pitch[w], angle_tol_deg),
                                 ("z", d_z[w], z_tol), ("A", d_a[w], a_tol), ("G", d_g[w], g_tol)):
            if not np.isfinite(value) or value > tol:
                why.append(f"{name} differs by {value:.3g}" if np.isfinite(value) else f"{name} unknown")
        if why:
            items.append({"index": w, "s": float(path.s[w]), "status_plan": path.status[w],
                          "status_check": b.status[w], "droll_deg": float(d_roll[w]), "dpitch_deg": float(d_pitch[w]),
                          "dz": float(d_z[w]), "dA": float(d_a[w]), "dG": float(d_g[w]), "why": "; ".join(why)})
    worst = {k: float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")
             for k, v in (("A", b.A), ("G", b.G))}
    both = rest_other & rest_plan
    largest = {k: float(np.nanmax(v[both])) if both.any() else float("nan")
               for k, v in (("droll_deg", d_roll), ("dpitch_deg", d_pitch), ("dz", d_z))}
    report = {"method": method, "tolerance": {"angle_deg": angle_tol_deg, "z": z_tol, "A": a_tol, "G": g_tol},
              "waypoints": len(path), "disagree": len(items), "worst": worst, "largest": largest,
              "not_rest": int((~rest_other).sum()), "disagreements": items,
              "check": {"roll_deg": np.degrees(b.roll).tolist(), "pitch_deg": np.degrees(b.pitch).tolist(),
                        "A": b.A.tolist(), "G": b.G.tolist(), "status": list(b.status)}}
    from ..result import json_ready

    report = json_ready(report)
    path.verify = report
    return report
