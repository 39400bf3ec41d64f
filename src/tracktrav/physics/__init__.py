"""The physics stabiliser: MuJoCo scene, Algorithm 1 (settle), Algorithm 2 (articulate), guards."""

from . import guards as _guards  # noqa: F401 - first: MuJoCo's warnings go to our errors, not a log file
from .scene import Scene, extract_patch, get_scene
from .batch import stable_states
from .state import Snapshot, StableState, stable_state

__all__ = ["Scene", "Snapshot", "StableState", "extract_patch", "get_scene", "stable_state", "stable_states"]
