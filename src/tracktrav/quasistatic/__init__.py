"""The fast quasi-static stabiliser (`method="quasistatic"`): the rest pose as the lowest potential
energy without penetration (an exact support solve), flippers by Algorithm 2 solved geometrically
(`tracktrav.geometry.flippers`), costs G, O, A fused in the kernel; compiled (numba, parallel).
See docs/quasistatic.md.

Public: `stable_states` (the contract both stabilisers implement) and `rest_pose` (one state's
rest, the physics' ``overlay="quasistatic"`` start).
"""

from .solver import QuasiStaticBatch, rest_pose, stable_state, stable_states

__all__ = ["QuasiStaticBatch", "rest_pose", "stable_state", "stable_states"]
