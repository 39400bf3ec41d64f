"""Open ROS 1 and ROS 2 bags with rosbags, pick one message, and write new bags whole or not at all.

Readable bags: ROS 1 (a ``.bag`` file), ROS 2 (a folder with ``metadata.yaml`` and ``.db3`` or
``.mcap`` files), or a bare ROS 2 storage file (``.mcap``, ``.db3``). Written bags: ``.bag`` is
ROS 1, ``.mcap`` a single MCAP file (ROS 2), any other name a ROS 2 folder (sqlite3). A bag is
written under a temporary name beside its target and renamed when complete, so a failure leaves
nothing behind.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ....errors import InputError, require
from .types import typestore

ROS1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


def _head(path: Path, n: int) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def check_bag(path) -> tuple[Path, int]:
    """``(path, ros)``: the bag's path and ROS version (1 or 2), checked by name and magic bytes.

    Raises
    ------
    InputError
        If the path does not exist or is not a bag.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"bag {path} does not exist")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise InputError(f"{path} is a folder without metadata.yaml: not a ROS 2 bag (expected a .bag file, "
                             "a ROS 2 bag folder, or a .mcap file)")
        return path, 2
    suffix = path.suffix.lower()
    head = _head(path, 16)
    if suffix == ".bag":
        if not head.startswith(ROS1_MAGIC):
            raise InputError(f"{path} is not a ROS 1 bag (it does not start with {ROS1_MAGIC.decode()!r})")
        return path, 1
    if suffix == ".mcap":
        if not head.startswith(MCAP_MAGIC):
            raise InputError(f"{path} is not an MCAP file (bad magic bytes)")
        return path, 2
    if suffix == ".db3":
        if not head.startswith(SQLITE_MAGIC):
            raise InputError(f"{path} is not a ROS 2 sqlite3 bag file (bad magic bytes)")
        return path, 2
    raise InputError(f"{path} is not a bag: expected a ROS 1 .bag file, a ROS 2 bag folder (metadata.yaml), "
                     "or a .mcap/.db3 file")


def is_bag(path) -> bool:
    """True when ``path`` names a bag by its form: a ``.bag``/``.mcap``/``.db3`` file or a folder with
    ``metadata.yaml`` (whether it is readable is checked when it is opened)."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in (".bag", ".mcap", ".db3")


class _Reader:
    """rosbags' AnyReader over one bag, with every failure turned into a one-line `InputError`."""

    def __init__(self, path):
        self.path, self.ros = check_bag(path)
        require("rosbags", "io")
        from rosbags.highlevel import AnyReader

        try:
            self.reader = AnyReader([self.path], default_typestore=typestore(2))
            self.reader.open()
        except Exception as exc:  # rosbags' ReaderError and friends, sqlite and yaml errors
            raise InputError(f"{self.path} is not a readable ROS {self.ros} bag ({_first_line(exc)})") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.reader.close()

    def topics(self) -> list[tuple[str, str, int]]:
        """(topic, message type, message count) of every connection, sorted by topic."""
        counts: dict[tuple[str, str], int] = {}
        for c in self.reader.connections:
            counts[(c.topic, c.msgtype)] = counts.get((c.topic, c.msgtype), 0) + int(c.msgcount)
        return sorted((t, m, n) for (t, m), n in counts.items())

    def deserialize(self, raw, msgtype):
        try:
            return self.reader.deserialize(raw, msgtype)
        except Exception as exc:
            raise InputError(f"{self.path}: a {msgtype} message cannot be decoded ({_first_line(exc)})") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]


def list_topics(path) -> list[tuple[str, str, int]]:
    """(topic, message type, count) of every topic in the bag at ``path``."""
    with _Reader(path) as r:
        return r.topics()


def describe_topics(topics) -> str:
    return ", ".join(f"{t} ({m}, {n} msg)" for t, m, n in topics) or "none"


@dataclass(frozen=True)
class BagMessage:
    """One message picked from a bag.

    Attributes
    ----------
    message : the rosbags message object. msgtype : its type, e.g. ``grid_map_msgs/msg/GridMap``.
    ros : 1 or 2. topic : str. index : its position among the topic's messages (0 = first).
    count : number of messages on the topic. stamp : header stamp, seconds (bag time if no header).
    """

    message: object
    msgtype: str
    ros: int
    topic: str
    index: int
    count: int
    stamp: float


def header_of(message):
    """The message's ``std_msgs/Header``: ``message.header``, or ``message.info.header`` (ROS 1 GridMap)."""
    if hasattr(message, "header"):
        return message.header
    info = getattr(message, "info", None)
    return getattr(info, "header", None)


def stamp_seconds(header) -> float:
    """Seconds of a header's stamp (ROS 1 and ROS 2 both give ``sec`` and ``nanosec`` in rosbags)."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def read_message(path, topic: str, msgtypes: tuple[str, ...], *, stamp: float | None = None,
                 index: int | None = None) -> BagMessage:
    """Read one message of ``topic`` from the bag at ``path``.

    Parameters
    ----------
    path : bag file or folder.
    topic : topic name, e.g. ``/grid_map``.
    msgtypes : the accepted message types (ROS 2 spelling, ``pkg/msg/Name``).
    stamp : float, optional
        Pick the message whose header stamp is nearest this time, seconds.
    index : int, optional
        Pick the topic's ``index``-th message (0 = first, -1 = last). Default: the last one.

    Raises
    ------
    InputError
        No such topic (the message lists the bag's topics and types), a topic of another type,
        an index out of range, both ``stamp`` and ``index``.
    """
    if stamp is not None and index is not None:
        raise InputError("give either a stamp or an index, not both")
    with _Reader(path) as r:
        topics = r.topics()
        conns = [c for c in r.reader.connections if c.topic == topic]
        if not conns:
            raise InputError(f"{r.path}: no topic {topic!r}; the bag holds: {describe_topics(topics)}")
        wrong = sorted({c.msgtype for c in conns if c.msgtype not in msgtypes})
        if wrong:
            raise InputError(f"{r.path}: topic {topic} holds {', '.join(wrong)} messages; expected "
                             f"{' or '.join(msgtypes)} (the bag holds: {describe_topics(topics)})")
        # stream the topic: only the picked message is kept (bags of scans can be large)
        count = sum(int(c.msgcount) for c in conns)
        if count == 0:
            raise InputError(f"{r.path}: topic {topic} has no messages")
        if stamp is None:
            k = count - 1 if index is None else int(index)
            if not -count <= k < count:
                raise InputError(f"{r.path}: topic {topic} has {count} message(s); --index must be in "
                                 f"[{-count}, {count - 1}], got {index}")
            k %= count
        best = None  # (distance to the stamp, position, msgtype, bag time, message)
        for position, (c, t, raw) in enumerate(r.reader.messages(connections=conns)):
            if stamp is None:
                if position == k:
                    best = (0.0, position, c.msgtype, t, r.deserialize(raw, c.msgtype))
                    break
                continue
            message = r.deserialize(raw, c.msgtype)
            header = header_of(message)
            distance = abs((stamp_seconds(header) if header is not None else t * 1e-9) - stamp)
            if best is None or distance < best[0]:
                best = (distance, position, c.msgtype, t, message)
        if best is None:
            raise InputError(f"{r.path}: topic {topic} lists {count} message(s) but fewer could be read")
        _, k, msgtype, t, message = best
        header = header_of(message)
        return BagMessage(message, msgtype, r.ros, topic, k, count,
                          stamp_seconds(header) if header is not None else t * 1e-9)


# ------------------------------------------------------------------ writing
@dataclass(frozen=True)
class OutMessage:
    """A message to write: ``topic``, ``msgtype``, the rosbags ``message``, bag time ``time_ns``,
    and ``latched`` (ROS 1 latching / ROS 2 transient-local QoS, as map servers publish)."""

    topic: str
    msgtype: str
    message: object
    time_ns: int
    latched: bool = True


def output_ros(path, ros: int | None = None) -> int:
    """The ROS version of an output bag: by suffix (``.bag`` 1, else 2), checked against ``ros``."""
    path = Path(path)
    by_name = 1 if path.suffix.lower() == ".bag" else 2
    if ros is None:
        return by_name
    if ros not in (1, 2):
        raise InputError(f"--ros must be 1 or 2, got {ros}")
    if ros != by_name:
        if ros == 1:
            raise InputError(f"a ROS 1 bag is a file ending in .bag; got {path.name!r} (name it {path.stem}.bag)")
        raise InputError(f"{path.name!r} ends in .bag, the ROS 1 format; a ROS 2 bag is a folder or a .mcap file")
    return ros


def _qos_latched():
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)

    return Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)


def write_bag(path, messages: list[OutMessage], ros: int | None = None) -> Path:
    """Write ``messages`` to a new bag at ``path`` (ROS 1 ``.bag``, ROS 2 ``.mcap`` or folder).

    An existing ``.bag`` or ``.mcap`` file is replaced; an existing folder is not (remove it first).

    Returns
    -------
    Path of the bag written.
    """
    require("rosbags", "io")
    path = Path(path)
    ros = output_ros(path, ros)
    if not path.parent.is_dir():
        raise InputError(f"output folder {path.parent} does not exist")
    is_file = ros == 1 or path.suffix.lower() == ".mcap"
    if path.exists() and (path.is_dir() or not is_file):
        raise InputError(f"{path} exists; a ROS 2 bag folder is not overwritten: remove it or choose another name")
    store = typestore(ros)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        if ros == 1:
            from rosbags.rosbag1 import Writer

            target = tmp / "out.bag"
            with Writer(target) as w:
                conns = {}
                for m in messages:
                    if m.topic not in conns:
                        conns[m.topic] = w.add_connection(m.topic, m.msgtype, typestore=store,
                                                          latching=1 if m.latched else 0)
                    w.write(conns[m.topic], int(m.time_ns), store.serialize_ros1(m.message, m.msgtype))
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            mcap = path.suffix.lower() == ".mcap"
            folder = tmp / "out"
            with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3) as w:
                conns = {}
                for m in messages:
                    if m.topic not in conns:
                        qos = [_qos_latched()] if m.latched else []
                        conns[m.topic] = w.add_connection(m.topic, m.msgtype, typestore=store,
                                                          offered_qos_profiles=qos)
                    w.write(conns[m.topic], int(m.time_ns), store.serialize_cdr(m.message, m.msgtype))
            target = next(folder.glob("*.mcap")) if mcap else folder
        os.replace(target, path)
    except InputError:
        raise
    except Exception as exc:  # rosbags' WriterError, serialisation errors
        raise InputError(f"cannot write the bag {path} ({_first_line(exc)})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path
