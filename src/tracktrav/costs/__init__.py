"""Traversability costs of a stable state (paper section 3.3): G (clearance), O (orientation), A (stability).

Each cost has a public numpy-level function (validated input, `InputError` on bad input) and a
``numba.njit`` kernel with the same maths that batch solvers call from their own njit loops.
"""

from .clearance import directed_hausdorff_grid, ground_clearance
from .surface_distance import directed_hausdorff_surface, point_triangle_dist2
from .orientation import check_weights, orientation_cost, orientation_cost_kernel
from .stability import (MERGE_DISTANCE, StabilityResult, angle_stability, angle_stability_cost_kernel,
                        angle_stability_kernel, support_polygon, support_polygon_kernel, tipover_angles,
                        tipover_angles_kernel)

__all__ = [
    "ground_clearance", "directed_hausdorff_grid", "directed_hausdorff_surface", "point_triangle_dist2",
    "orientation_cost", "orientation_cost_kernel", "check_weights",
    "angle_stability", "support_polygon", "tipover_angles", "StabilityResult", "MERGE_DISTANCE",
    "angle_stability_kernel", "angle_stability_cost_kernel", "support_polygon_kernel", "tipover_angles_kernel",
]
