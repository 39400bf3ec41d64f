"""The fast quasi-static stabiliser (`method="quasistatic"`): rest pose by minimum potential energy
without penetration, flippers by Algorithm 2 solved geometrically, costs G, O, A; batched and
compiled (numba, parallel). See docs/quasistatic.md."""

from .solver import assess_batch, assess_one

__all__ = ["assess_one", "assess_batch"]
