"""The fast quasi-static stabiliser (`method="quasistatic"`): the rest pose as the lowest potential
energy without penetration (an exact support solve), flippers by Algorithm 2 solved geometrically,
costs G, O, A fused in the kernel; compiled (numba, parallel). See docs/quasistatic.md.

Public: `stable_states` (the contract both stabilisers implement), `rest_pose` (one state's rest,
the physics' ``overlay="quasistatic"`` start), and the geometric Algorithm 2's numba kernels the
physics' Algorithm 2 shares: `flipper_frame` (flipper k's frame at alpha = 0) and `first_contact`
(its first-contact angle and a flag, `CONTACT` or `AT_LIMIT`; in contact within `GRAZE` m of the
surface), documented in `tracktrav.quasistatic._flippers`.
"""

from ._flippers import AT_LIMIT, CONTACT, GRAZE, first_contact, flipper_frame
from .solver import QuasiStaticBatch, rest_pose, stable_state, stable_states

__all__ = ["AT_LIMIT", "CONTACT", "GRAZE", "QuasiStaticBatch", "first_contact", "flipper_frame", "rest_pose",
           "stable_state", "stable_states"]
