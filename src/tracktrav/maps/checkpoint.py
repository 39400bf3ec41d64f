"""Resumable maps: a sidecar `.npz` that holds the finished rows of a map being computed.

`cost_map` works in chunks of map rows; after each chunk it rewrites the sidecar (atomically:
a temporary file, then a rename), so an interrupted run (Ctrl-C, a killed job) loses at most the
chunk in flight. A rerun with the same inputs loads the finished rows and computes the rest; a
rerun with different inputs is refused with a message that names what differs. The sidecar
holds arrays and a JSON fingerprint only (no pickle).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from .._typing import PathLike
from ..errors import InputError

FORMAT = "tracktrav-costmap-checkpoint-1"


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def robot_digest(robot) -> str:
    """A digest of everything in a robot model that changes its physics (not its name or source)."""
    d = dataclasses.asdict(robot)
    for key in ("source", "description"):
        d.pop(key, None)
    return _sha(json.dumps(d, sort_keys=True, default=str).encode())


def terrain_digest(terrain) -> str:
    """A digest of a terrain's heights (NaN included), resolution and origin (and frame, for a window)."""
    h = hashlib.sha256(np.ascontiguousarray(terrain.heights, dtype="<f8").tobytes())
    h.update(np.asarray([terrain.resolution, *terrain.origin], dtype="<f8").tobytes())
    offset = tuple(getattr(terrain, "grid_offset", (0, 0)))
    if offset != (0, 0):  # a window of a larger DEM: its lookups are in that DEM's frame
        h.update(np.asarray([*terrain.grid_origin, *offset], dtype="<f8").tobytes())
    return h.hexdigest()[:16]


def run_fingerprint(terrain, robot, n_yaw: int, stride: int, method: str, options) -> dict[str, str]:
    """What makes two map runs the same, item by item (each a short printable string)."""
    rows, cols = terrain.shape
    return {
        "robot": f"{robot.name} ({robot_digest(robot)})",
        "terrain": f"{rows} x {cols} cells at {terrain.resolution:g} m ({terrain_digest(terrain)})",
        "yaws": str(int(n_yaw)),
        "stride": str(int(stride)),
        "method": str(method),
        "options": _sha(repr(options).encode()),
    }


class Checkpoint:
    """The sidecar file of one map run.

    Parameters
    ----------
    path : path of the sidecar `.npz` (see `Checkpoint.beside`).
    """

    def __init__(self, path):
        self.path = Path(path)

    @classmethod
    def beside(cls, output: PathLike) -> "Checkpoint":
        """The sidecar next to a map output: ``OUT.npz`` -> ``OUT.checkpoint.npz``."""
        output = Path(output)
        return cls(output.with_name(output.stem + ".checkpoint.npz"))

    def exists(self) -> bool:
        return self.path.exists()

    def remove(self) -> None:
        """Delete the sidecar (once the finished map is written)."""
        self.path.unlink(missing_ok=True)

    def load(self, fingerprint: dict[str, str]) -> dict | None:
        """The finished rows saved by an earlier run with ``fingerprint``, or None if there is none.

        Returns
        -------
        dict with ``done`` (rows,) bool, ``layers`` {name: (n_yaw, rows, cols)}, ``valid`` and
        ``reason_code`` (n_yaw, rows, cols), ``reasons`` list of str.

        Raises
        ------
        InputError
            If the sidecar is unreadable or was made with different inputs (naming them).
        """
        if not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                if meta.get("format") != FORMAT:
                    raise InputError(f"checkpoint {self.path} is not a tracktrav map checkpoint "
                                     f"(format {meta.get('format')!r}, expected {FORMAT!r}); delete it")
                out = {"done": data["done"].astype(bool), "valid": data["valid"].astype(bool),
                       "reason_code": data["reason_code"].astype(np.int16), "reasons": list(meta["reasons"]),
                       "layers": {k[len("layer_"):]: np.array(data[k]) for k in data.files
                                  if k.startswith("layer_")}}
        except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as exc:
            raise InputError(f"checkpoint {self.path} is unreadable ({exc}); delete it to start over") from None
        saved = meta.get("fingerprint", {})
        diffs = [f"{k} {saved.get(k, '(none)')} there, {v} now" for k, v in fingerprint.items()
                 if saved.get(k) != v]
        if diffs:
            raise InputError(f"checkpoint {self.path} was made with different inputs ({'; '.join(diffs)}): "
                             f"rerun with the same inputs to resume, or delete it to start over")
        return out

    def save(self, fingerprint: dict[str, str], done, layers: dict, valid, reason_code, reasons) -> None:
        """Write the finished rows (atomically: a temporary file, then a rename)."""
        meta = {"format": FORMAT, "fingerprint": fingerprint, "reasons": list(reasons)}
        arrays = {f"layer_{k}": v for k, v in layers.items()}
        from .._files import atomic_output

        with atomic_output(self.path, "checkpoint") as tmp, open(tmp, "wb") as f:
            np.savez(f, meta=np.asarray(json.dumps(meta)), done=np.asarray(done, bool),
                     valid=np.asarray(valid, bool), reason_code=np.asarray(reason_code, np.int16), **arrays)
