"""The physics stabiliser: MuJoCo scene, Algorithm 1 (settle), Algorithm 2 (articulate), guards."""

from .scene import Scene, extract_patch, get_scene
from .state import Snapshot, StableState, stable_state

__all__ = ["Scene", "Snapshot", "StableState", "extract_patch", "get_scene", "stable_state"]
