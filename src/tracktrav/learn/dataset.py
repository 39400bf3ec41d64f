"""The learning dataset on disk: a folder with a JSON manifest and one file per written chunk.

Layout of a dataset folder::

    manifest.json            who made it: robot name + model hash, seed, method, sampler, ranges, ...
    data/chunk-00000000.parquet   (or .csv) the rows of one chunk, keyed by the ``index`` column
    ...

Chunks are written to a temporary name and renamed, so a chunk file is either complete or absent:
an interruption loses at most the chunks in flight. Reopening the folder with the same manifest
resumes (`DatasetFolder.done` says which sample indices are already there); another robot, seed,
method, sampler, range or format is refused with a one-line error and nothing is touched.
Formats are open (Parquet through pyarrow, the ``learn`` extra, or CSV); nothing is pickled.

A chunk that cannot be read (truncated by a full disk, emptied, without its ``index`` column) is
named in a one-line error; ``repair=True`` (``learn --repair``) moves such chunks into
``damaged/`` and their rows are recomputed. One writer at a time: `dataset_lock` holds the file
``.lock`` (the writer's pid) while a run writes, and a second writer is refused in one line.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, require
from ..robot.model import RobotModel
from .patches import FeatureRanges

MANIFEST = "manifest.json"
DATASET_FORMAT = "tracktrav-mobility-dataset"
DATASET_VERSION = 1
FORMATS = ("parquet", "csv")

_INT = ("index", "noise_seed", "steps")
_BOOL = ("valid", "converged")
_STR = ("reason",)


def robot_hash(robot: RobotModel) -> str:
    """A short SHA-256 of the robot's physical description (its name, source and description excluded)."""
    data = dataclasses.asdict(robot)
    for key in ("source", "description"):
        data.pop(key, None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Manifest:
    """Identity of a dataset: everything that changes its rows.

    Attributes
    ----------
    robot_name, robot_hash : the robot and `robot_hash` of its model.
    seed : int; method : ``physics`` / ``quasistatic``; sampler : see `patches.SAMPLERS`;
    ranges : FeatureRanges; resolution : metres per cell of the patches;
    options : dict of the `AssessOptions` used; format : ``parquet`` or ``csv``;
    evaluator : ``assess``, or the ``module.qualname`` of the callable that stood in for it
        (`samples.evaluator_name`).
    """

    robot_name: str
    robot_hash: str
    seed: int
    method: str
    sampler: str
    ranges: FeatureRanges
    resolution: float
    options: dict
    format: str = "parquet"
    evaluator: str = "assess"

    def to_dict(self) -> dict:
        return {"format_name": DATASET_FORMAT, "version": DATASET_VERSION,
                "robot": {"name": self.robot_name, "hash": self.robot_hash}, "seed": int(self.seed),
                "method": self.method, "sampler": self.sampler, "ranges": self.ranges.to_dict(),
                "resolution": float(self.resolution), "options": _jsonable(self.options),
                "format": self.format, "evaluator": self.evaluator}

    @classmethod
    def from_dict(cls, data: dict, where: str) -> "Manifest":
        if not isinstance(data, dict) or data.get("format_name") != DATASET_FORMAT:
            raise InputError(f"{where} is not a tracktrav dataset manifest")
        if data.get("version") != DATASET_VERSION:
            raise InputError(f"{where} is dataset version {data.get('version')!r}; this tracktrav reads "
                             f"version {DATASET_VERSION}: use another output folder")
        try:
            return cls(robot_name=data["robot"]["name"], robot_hash=data["robot"]["hash"], seed=int(data["seed"]),
                       method=data["method"], sampler=data["sampler"],
                       ranges=FeatureRanges.from_dict(data["ranges"]), resolution=float(data["resolution"]),
                       options=dict(data["options"]), format=data["format"], evaluator=data["evaluator"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{where} is a damaged dataset manifest (missing or bad {exc})") from None

    def differences(self, other: "Manifest") -> list[str]:
        """Human-readable ``field (this vs other)`` for every field that differs."""
        a, b = self.to_dict(), other.to_dict()
        out = []
        if a["robot"] != b["robot"]:
            out.append(f"robot ({a['robot']['name']} model {a['robot']['hash']} vs "
                       f"{b['robot']['name']} model {b['robot']['hash']})")
        for key in ("seed", "method", "sampler", "ranges", "resolution", "options", "format", "evaluator"):
            if a[key] != b[key]:
                out.append(f"{key} ({_short(a[key])} vs {_short(b[key])})")
        return out


def _short(value) -> str:
    text = json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else str(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    return value


def _write_json_atomic(path: Path, data) -> None:
    from .._files import write_text_atomic

    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n", "JSON file")


LOCK = ".lock"
DAMAGED = "damaged"


class DamagedChunkError(InputError):
    """A chunk file of the dataset cannot be read; the message names it and the way out."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


@contextlib.contextmanager
def dataset_lock(path):
    """Hold ``path/.lock`` while writing into the dataset folder ``path`` (created if missing).

    Raises
    ------
    InputError
        Another live process holds the lock. A lock left by a dead process is taken over.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"output {path} exists and is not a folder")
    existing = next((p for p in path.absolute().parents if p.exists()), None)
    if existing is not None and not existing.is_dir():
        raise InputError(f"output {path}: {existing} is a file, not a folder")
    created = [p for p in (path.absolute(), *path.absolute().parents) if not p.exists()]  # made here, innermost first
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the dataset folder {path}: {exc.strerror or type(exc).__name__}") from None
    lock = path / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            try:
                owner = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                owner = 0
            if owner and owner != os.getpid() and _pid_alive(owner):
                raise InputError(f"dataset folder {path} is being written by another process (pid {owner}, "
                                 f"see {lock}): wait for it to finish or use another folder") from None
            with contextlib.suppress(OSError):
                lock.unlink()  # stale: its writer died
    else:
        raise InputError(f"cannot take the lock {lock}: remove it if no tracktrav run is writing there")
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        yield path
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        for folder in created:  # only folders left empty: a run refused before writing leaves nothing
            try:
                folder.rmdir()
            except OSError:
                break


class DatasetFolder:
    """An open dataset folder (create with `open_dataset`)."""

    def __init__(self, path: Path, manifest: Manifest):
        self.path = Path(path)
        self.manifest = manifest
        self.data_dir = self.path / "data"

    @property
    def suffix(self) -> str:
        return "." + self.manifest.format

    def chunk_files(self) -> list[Path]:
        """The complete chunk files, sorted by name."""
        if not self.data_dir.is_dir():
            return []
        return sorted(p for p in self.data_dir.iterdir() if p.name.startswith("chunk-") and p.suffix == self.suffix)

    def done(self) -> np.ndarray:
        """Sorted unique sample indices already written, int64."""
        parts = [self._read_file(p, ["index"])["index"] for p in self.chunk_files()]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)

    def write_chunk(self, columns: dict[str, np.ndarray]) -> Path:
        """Write one chunk atomically (temporary file + rename); returns its path."""
        index = np.asarray(columns["index"])
        if len(index) == 0:
            raise InputError("cannot write an empty chunk")
        self.data_dir.mkdir(parents=True, exist_ok=True)
        final = self.data_dir / f"chunk-{int(index.min()):08d}{self.suffix}"
        k = 0
        while final.exists():  # a resumed run may start a chunk at an index seen before
            k += 1
            final = self.data_dir / f"chunk-{int(index.min()):08d}-{k}{self.suffix}"
        tmp = self.data_dir / f".{final.name}.{os.getpid()}.tmp"
        if self.manifest.format == "parquet":
            pa = require("pyarrow", "learn")
            pq = require("pyarrow.parquet", "learn")
            table = pa.table({k: (v.tolist() if v.dtype == object else v) for k, v in columns.items()})
            pq.write_table(table, tmp)
        else:
            _write_csv(tmp, columns)
        os.replace(tmp, final)
        return final

    def read(self, columns: list[str] | None = None, limit: int | None = None) -> dict[str, np.ndarray]:
        """Every row, sorted by ``index`` and unique per index; optionally only indices < ``limit``."""
        if columns is not None:
            columns = list(dict.fromkeys(["index", *columns]))
        parts = [self._read_file(p, columns) for p in self.chunk_files()]
        if not parts:
            return {}
        table = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        index = table["index"]
        _, first = np.unique(index, return_index=True)
        keep = first[index[first] < limit] if limit is not None else first
        return {k: v[keep] for k, v in table.items()}

    def _read_file(self, path: Path, columns: list[str] | None) -> dict[str, np.ndarray]:
        try:
            out = self._read_file_raw(path, columns)
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - pyarrow's and csv's errors have no common base
            reason = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
            if isinstance(exc, StopIteration):
                reason = "the file is empty"
            raise DamagedChunkError(f"dataset chunk {path} is damaged ({reason}): rerun with --repair to move it "
                                    f"into {self.path / DAMAGED} and recompute its rows") from None
        if "index" not in out or (columns is None and len({len(v) for v in out.values()}) > 1):
            raise DamagedChunkError(f"dataset chunk {path} is damaged (no 'index' column, or columns of "
                                    f"different lengths): rerun with --repair to move it into "
                                    f"{self.path / DAMAGED} and recompute its rows")
        return out

    def repair(self) -> list[Path]:
        """Move every chunk that cannot be read into ``damaged/``; returns their new paths."""
        moved = []
        for chunk in self.chunk_files():
            try:
                self._read_file(chunk, None)
            except DamagedChunkError:
                target_dir = self.path / DAMAGED
                target_dir.mkdir(exist_ok=True)
                target = target_dir / chunk.name
                k = 0
                while target.exists():
                    k += 1
                    target = target_dir / f"{chunk.name}.{k}"
                os.replace(chunk, target)
                moved.append(target)
        return moved

    def _read_file_raw(self, path: Path, columns: list[str] | None) -> dict[str, np.ndarray]:
        if self.manifest.format == "parquet":
            pq = require("pyarrow.parquet", "learn")
            table = pq.read_table(path, columns=columns)
            out = {}
            for name in table.column_names:
                values = table.column(name).to_numpy(zero_copy_only=False)
                out[name] = values.astype(object) if name in _STR else values
            return out
        return _read_csv(path, columns)


def _write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    n = len(columns[names[0]])
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for i in range(n):
            writer.writerow([_csv_cell(name, columns[name][i]) for name in names])


def _csv_cell(name, value) -> str:
    if name in _BOOL:
        return "1" if value else "0"
    if name in _INT:
        return str(int(value))
    if name in _STR:
        return str(value)
    return repr(float(value))  # repr round-trips float64 exactly


def _read_csv(path: Path, columns: list[str] | None) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        text = fh.read()
    if not text.endswith("\n"):  # the writer ends every row: a file cut short ends mid-row
        raise ValueError("the file ends in the middle of a row (truncated)")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader)
    rows = list(reader)
    if any(len(r) != len(header) for r in rows):
        raise ValueError(f"a row does not have the {len(header)} cells of the header")
    out = {}
    for k, name in enumerate(header):
        if columns is not None and name not in columns:
            continue
        cells = [r[k] for r in rows]
        if name in _INT:
            out[name] = np.array([int(c) for c in cells], dtype=np.int64)
        elif name in _BOOL:
            out[name] = np.array([c == "1" for c in cells], dtype=bool)
        elif name in _STR:
            out[name] = np.array(cells, dtype=object)
        else:
            out[name] = np.array([float(c) for c in cells], dtype=np.float64)
    return out


def open_dataset(path, manifest: Manifest, *, repair: bool = False) -> DatasetFolder:
    """Create the dataset folder ``path`` for ``manifest``, or reopen it to resume.

    Raises
    ------
    InputError
        The folder holds a dataset made with another robot, seed, method, ... (the message names
        what differs), or holds other files and no manifest. Nothing in the folder is changed.
    """
    if manifest.format not in FORMATS:
        raise InputError(f"unknown dataset format {manifest.format!r}; expected one of {', '.join(FORMATS)}")
    if manifest.format == "parquet":
        require("pyarrow.parquet", "learn")  # before anything is written (CSV needs nothing)
    path = Path(path)
    file = path / MANIFEST
    if path.exists() and not path.is_dir():
        raise InputError(f"output {path} exists and is not a folder")
    if file.is_file():
        try:
            data = json.loads(file.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"{file} cannot be read as JSON ({exc.__class__.__name__}): use another folder") from None
        existing = Manifest.from_dict(data, str(file))
        diff = existing.differences(manifest)
        if diff:
            raise InputError(f"output folder {path} holds a dataset made with other settings; it differs in "
                             f"{'; '.join(diff)} (folder vs this run): use another folder or the same settings "
                             "(nothing was changed)")
        folder = DatasetFolder(path, existing)
    else:
        if path.is_dir() and (path / "data").exists():
            raise InputError(f"output folder {path} has a data/ folder but no {MANIFEST}: use an empty or new folder")
        path.mkdir(parents=True, exist_ok=True)
        _write_json_atomic(file, manifest.to_dict())
        folder = DatasetFolder(path, manifest)
    if folder.data_dir.is_dir():  # leftovers of a chunk that was being written when the run died
        for tmp in folder.data_dir.glob(".chunk-*.tmp"):
            tmp.unlink()
    if repair:
        folder.repair()
    return folder


def read_dataset(path, limit: int | None = None) -> tuple[Manifest, dict[str, np.ndarray]]:
    """Read a dataset folder: its manifest and all rows (sorted by index)."""
    path = Path(path)
    file = path / MANIFEST
    if not file.is_file():
        raise InputError(f"{path} is not a dataset folder (no {MANIFEST})")
    manifest = Manifest.from_dict(json.loads(file.read_text()), str(file))
    return manifest, DatasetFolder(path, manifest).read(limit=limit)


def write_json(path, data) -> None:
    """Write JSON atomically (NaN written as null)."""
    _write_json_atomic(Path(path), _nan_to_none(data))


def _nan_to_none(value):
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_nan_to_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
