"""Recording runs as rosbag2 bags with MCAP storage (no rclpy here).

BagRecorder opens a new rosbag2 bag (a folder with metadata.yaml and one .mcap file, written by the
`rosbags` package: readable by `ros2 bag info`, `ros2 bag play` and Foxglove), adds one connection per
topic with the message definition from the rosbags ROS 2 Jazzy typestore, and writes each message's
CDR bytes as they came over the wire with a receive time in nanoseconds. It is bounded: once
`max_bytes` of message data or `max_seconds` since the first message are reached it stops, closes
the bag and says so once. close() finishes metadata.yaml; a bag that is never closed is not valid.
The rclpy side (raw subscriptions that feed a recorder) is watschel_core.ros.record_topics.
"""
from __future__ import annotations

import datetime
import os
import time
from pathlib import Path

import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

MAX_BYTES = 500 * 1024 * 1024  # message data per bag; the twin at 100 Hz writes about 60 kB a second
MAX_SECONDS = 3600.0           # s from the first message to the last one recorded
BAG_VERSION = 9                # rosbag2 metadata version written (Jazzy reads 8 and 9)


QOS_DURABILITY = {"volatile": QosDurability.VOLATILE, "transient_local": QosDurability.TRANSIENT_LOCAL}
QOS_RELIABILITY = {"reliable": QosReliability.RELIABLE, "best_effort": QosReliability.BEST_EFFORT}
_NO_TIME = QosTime(0x7FFFFFFF, 0xFFFFFFFF)   # rosbag2's "infinite" deadline/lifespan/lease


class BagError(ValueError):
    """A bag that cannot be written or read; the message names the path."""


def offered_qos(depth: int = 10, reliability: str = "reliable", durability: str = "volatile") -> Qos:
    """The offered QoS profile a connection records in metadata.yaml (what `ros2 bag play` republishes with):
    keep-last `depth`, reliability 'reliable'/'best_effort', durability 'volatile'/'transient_local'."""
    if reliability not in QOS_RELIABILITY or durability not in QOS_DURABILITY:
        raise BagError(f"QoS must be reliability in {list(QOS_RELIABILITY)} and durability in {list(QOS_DURABILITY)}, "
                       f"got {reliability!r}, {durability!r}")
    return Qos(QosHistory.KEEP_LAST, int(depth), QOS_RELIABILITY[reliability], QOS_DURABILITY[durability],
               _NO_TIME, _NO_TIME, QosLiveliness.AUTOMATIC, _NO_TIME, False)


def typestore():
    """The ROS 2 Jazzy message definitions (rosbags), for writing definitions and deserialising."""
    return get_typestore(Stores.ROS2_JAZZY)


def new_bag_path(folder: str, prefix: str) -> str:
    """A path inside `folder` no bag has yet: <prefix>_<UTC date-time>[_<n>]."""
    base = os.path.join(folder, f"{prefix}_{datetime.datetime.now(datetime.timezone.utc):%Y%m%d_%H%M%S}")
    path, n = base, 1
    while os.path.exists(path):
        n += 1
        path = f"{base}_{n}"
    return path


class BagRecorder:
    """One rosbag2 MCAP bag being written: add(topic, type) once per topic, then write(topic, bytes, t_ns)."""

    def __init__(self, path: str, max_bytes: int = MAX_BYTES, max_seconds: float = MAX_SECONDS):
        self.path, self.max_bytes, self.max_seconds = path, max_bytes, max_seconds
        self.store = typestore()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.bytes, self.first_ns, self.stopped = 0, None, ""
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            self.writer = Writer(Path(path), version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except (WriterError, OSError) as e:
            raise BagError(f"cannot write a bag at {path}: {e}") from None

    @property
    def open(self) -> bool:
        return self.writer is not None

    def add(self, topic: str, msgtype: str, qos: Qos | None = None) -> None:
        """A topic of type `msgtype` ('sensor_msgs/msg/JointState') offered with `qos` (default offered_qos());
        KeyError-free: BagError if the type is unknown."""
        if msgtype not in self.store.types:
            raise BagError(f"{self.path}: message type '{msgtype}' is not in the ROS 2 Jazzy typestore")
        self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store,
                                                             offered_qos_profiles=[qos or offered_qos()])
        self.counts[topic] = 0

    def describe(self, key: str, value) -> None:
        """A key/value of the run (foot design, servo model, gait...) in metadata.yaml's custom_data; `value`
        is stored as its text."""
        if self.writer is None:
            raise BagError(f"{self.path}: the bag is closed")
        self.writer.set_custom_data(str(key), str(value))

    def write(self, topic: str, data: bytes, t_ns: int | None = None) -> bool:
        """Write one message's CDR bytes received at t_ns (default now); False once the bag is closed.

        Reaching max_bytes or max_seconds closes the bag; `stopped` then says why."""
        if self.writer is None:
            return False
        t_ns = time.time_ns() if t_ns is None else int(t_ns)
        self.first_ns = t_ns if self.first_ns is None else self.first_ns
        if self.bytes + len(data) > self.max_bytes:
            return self._stop(f"reached the size limit of {self.max_bytes} bytes")
        if (t_ns - self.first_ns) / 1e9 > self.max_seconds:
            return self._stop(f"reached the duration limit of {self.max_seconds:g} s")
        self.writer.write(self.connections[topic], t_ns, bytes(data))
        self.bytes += len(data)
        self.counts[topic] += 1
        return True

    def _stop(self, why: str) -> bool:
        self.stopped = why
        self.close()
        return False

    def close(self) -> None:
        """Finish the bag (metadata.yaml); safe to call twice."""
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.close()

    def summary(self) -> str:
        total = sum(self.counts.values())
        return f"{total} messages on {len(self.counts)} topics, {self.bytes} bytes, in {self.path}"


def read_messages(path: str, topics=None):
    """[(topic, msgtype, t_ns, message)] of a bag, deserialised with the Jazzy typestore; BagError if it
    is missing or cannot be read."""
    store = typestore()
    if not os.path.isfile(os.path.join(path, "metadata.yaml")):
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    try:
        with Reader(Path(path)) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            return [(c.topic, c.msgtype, t, store.deserialize_cdr(raw, c.msgtype))
                    for c, t, raw in reader.messages(connections=conns)]
    except (ReaderError, OSError, KeyError, ValueError, IndexError, EOFError) as e:
        raise BagError(f"{path}: cannot read the bag: {' '.join(str(e).split()) or type(e).__name__}") from None


def read_description(path: str) -> dict:
    """The run's key/values a recorder stored with describe() (metadata.yaml custom_data; {} if none);
    BagError if the bag or its metadata cannot be read."""
    meta = os.path.join(path, "metadata.yaml")
    try:
        with open(meta, encoding="utf-8") as f:
            info = yaml.safe_load(f)["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as e:
        raise BagError(f"{path}: cannot read {meta}: {' '.join(str(e).split()) or type(e).__name__}") from None
    custom = info.get("custom_data") or {}
    if not isinstance(custom, dict):
        raise BagError(f"{meta}: custom_data must be a mapping, got {type(custom).__name__}")
    return {str(k): str(v) for k, v in custom.items()}
