"""`quasistatic._gaps.primitive_gap`, the one home of a point's gap to a robot primitive (used by the
support solve's `vertex_gaps` and the equilibrium's contacts), against plain numpy formulas written
here: the box's bottom face, a track's stadium and a flipper hull's half-planes.
"""

from __future__ import annotations

import numpy as np
import pytest

from tracktrav import RobotModel
from tracktrav.quasistatic._gaps import primitive_gap
from tracktrav.robot.compiled import compile_robot


def _numpy_gap(kind, center, half, edges, u0, u2):
    """(gap, d/du0, d/du2) by the definitions of the module docstring of `_gaps`."""
    if kind == 0:  # depth under the bottom face z = center_z - half_z
        return (center[2] - half[2]) - u2, 0.0, -1.0
    if kind == 2:  # the most violated half-plane n . (x, z) <= d
        g = edges[:, 0] * u0 + edges[:, 1] * u2 - edges[:, 2]
        k = int(np.argmax(g))
        return g[k], edges[k, 0], edges[k, 1]
    # distance to the axle segment x in [cx - hx, cx + hx], z = cz, minus the radius half_z
    nearest = np.clip(u0, center[0] - half[0], center[0] + half[0])
    d = np.array([u0 - nearest, u2 - center[2]])
    rho = np.hypot(*d)
    return rho - half[2], d[0] / rho, d[1] / rho


@pytest.mark.parametrize("name", ["talos"])
def test_primitive_gap_matches_the_numpy_formulas(name):
    a = compile_robot(RobotModel.load(name)).arrays
    rng = np.random.default_rng(4)
    kinds = set()
    for q in range(a.prim_kind.shape[0]):
        kind = int(a.prim_kind[q])
        kinds.add(kind)
        edges = a.prim_edges[a.prim_eidx[q]:a.prim_eidx[q + 1]]
        for u0, u2 in a.prim_center[q, [0, 2]] + rng.uniform(-0.4, 0.4, (50, 2)):
            got = primitive_gap(kind, a.prim_center[q], a.prim_half[q], a.prim_edges, a.prim_eidx[q],
                                a.prim_eidx[q + 1], u0, u2)
            np.testing.assert_allclose(got, _numpy_gap(kind, a.prim_center[q], a.prim_half[q], edges, u0, u2),
                                       rtol=0, atol=1e-12)
    assert kinds == {0, 1, 2}  # box, tracks and flipper hulls all checked


def test_primitive_gap_is_undefined_on_a_track_axle():
    a = compile_robot(RobotModel.load("talos")).arrays
    q = int(np.flatnonzero(a.prim_kind == 1)[0])
    c = a.prim_center[q]
    gap, g0, g2 = primitive_gap(1, c, a.prim_half[q], a.prim_edges, 0, 0, c[0], c[2])
    assert np.isnan(gap) and (g0, g2) == (0.0, 0.0)
