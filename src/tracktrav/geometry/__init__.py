"""The geometry kernels the stabilisers and costs share (numba, each with a plain numpy twin in the tests).

One home per job, below `robot/` and `costs/`:

* flipper first contact, Algorithm 2 by geometry: `geometry.flippers` (`first_contact`,
  `first_contacts`; the MuJoCo loop of `physics.articulate` is its oracle);
* the support polygon's hull: `geometry.hull` (`support_polygon_kernel`);
* surface lookups on the DEM's triangulation, in a window's frame: `terrain.surface` (`grid_height`,
  `grid_height_gradient`, `footprint_code`), the terrain layer below this one;
* rotations: `transforms` (`rotation_rpy_kernel`, `_rpy_from_plane`, twins of `matrix_from_rpy`,
  `rpy_from_plane`), the ground floor;
* plane moments: `terrain.features.add_plane_moments` (twin: `fit_plane`).
"""
