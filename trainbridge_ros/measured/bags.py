"""Strain bags: write this package's format; read the strain of many message types from any rosbag2 bag."""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .bulkwrite import bulk_capable, write_block
from .recording import MeasuredDataError, Recording

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"
SCALARS = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")
ARRAYS = ("std_msgs/msg/Float32MultiArray", "std_msgs/msg/Float64MultiArray")
CLOUD = "sensor_msgs/msg/PointCloud2"
SUPPORTED = (JOINT_STATE, CLOUD, *SCALARS, *ARRAYS)
META_KEY = "trainbridge_ros.gauges"
FRAME = "measured"
PC2_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


class JointStateTemplate:
    """CDR bytes of this package's strain message with the stamp and positions left to fill in.

    Serializing one message per sample with the generic serializer costs several microseconds; the
    names, frame and empty fields are the same in every sample, so they are serialized once.
    """

    def __init__(self, names: list[str]) -> None:
        self.n = len(names)
        marker = np.full(self.n, np.pi)
        cls = TYPESTORE.types[JOINT_STATE]
        header = TYPESTORE.types["std_msgs/msg/Header"](stamp=TYPESTORE.types["builtin_interfaces/msg/Time"](
            sec=0, nanosec=0), frame_id=FRAME)
        raw = bytes(TYPESTORE.serialize_cdr(cls(header=header, name=names, position=marker, velocity=np.zeros(0),
                                                effort=np.zeros(0)), JOINT_STATE))
        at = raw.rindex(marker.tobytes())
        self.prefix, self.suffix = raw[12:at], raw[at + 8 * self.n:]
        self.encapsulation = raw[:4]
        self.dtype = np.dtype([("encapsulation", "V4"), ("sec", "<i4"), ("nanosec", "<u4"),
                               ("prefix", f"V{len(self.prefix)}"), ("position", "<f8", (self.n,)),
                               ("suffix", f"V{len(self.suffix)}")])
        self.row = np.frombuffer(raw, dtype=self.dtype)

    def message(self, ns: int, position: np.ndarray) -> bytes:
        """The serialized JointState of one sample at ns with position (channels,) float64."""
        return b"".join((self.encapsulation, struct.pack("<iI", ns // 10**9, ns % 10**9), self.prefix,
                         position.tobytes(), self.suffix))

    def messages(self, stamps_ns: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """The serialized messages of a block as a structured array (one message a row)."""
        out = np.repeat(self.row, len(stamps_ns))
        out["sec"], out["nanosec"] = np.divmod(stamps_ns, 10**9)
        out["position"] = positions
        return out


class SameLayout:
    """Where the positions sit in a little-endian CDR JointState, and the bytes around them.

    A message of the same length and the same bytes around the stamp and positions has the same names,
    frame, velocity and effort: its stamp and positions are read in place (a few us instead of a
    deserialization). Anything else goes through the deserializer.
    """

    def __init__(self, raw: bytes, offset: int, n: int) -> None:
        self.length, self.offset, self.end = len(raw), offset, offset + 8 * n
        self.head, self.prefix, self.suffix, self.n = raw[:4], raw[12:offset], raw[self.end:], n

    @classmethod
    def of(cls, raw: bytes, position: np.ndarray) -> SameLayout | None:
        """The layout of raw, or None when it is not little-endian CDR or the walk does not find position."""
        if raw[:2] != b"\x00\x01" or len(position) == 0:
            return None
        try:
            offset, n = _position_offset(raw)
            found = np.frombuffer(raw, "<f8", n, offset)
        except (struct.error, ValueError):
            return None
        return cls(raw, offset, n) if n == len(position) and np.array_equal(found, position) else None

    def matches(self, raw: bytes | memoryview) -> bool:
        return (len(raw) == self.length and raw[:4] == self.head and raw[12:self.offset] == self.prefix
                and raw[self.end:] == self.suffix)

    def stamp_ns(self, raw: bytes | memoryview) -> int:
        sec, nanosec = struct.unpack_from("<iI", raw, 4)
        return sec * 10**9 + nanosec

    def positions(self, raw: bytes | memoryview) -> np.ndarray:
        return np.frombuffer(raw, "<f8", self.n, self.offset)


def _position_offset(raw: bytes) -> tuple[int, int]:
    """(byte offset, count) of JointState.position: walk header.frame_id and name (CDR alignment from byte 4)."""
    def align(offset: int, size: int) -> int:
        return offset + (-(offset - 4)) % size

    def uint(offset: int) -> int:
        return struct.unpack_from("<I", raw, offset)[0]

    offset = 12  # encapsulation (4) and stamp (8)
    offset += 4 + uint(offset)  # frame_id: length with its NUL, then the bytes
    offset = align(offset, 4)
    n_names, offset = uint(offset), offset + 4
    for _ in range(n_names):
        offset = align(offset, 4)
        offset += 4 + uint(offset)
    offset = align(offset, 4)
    count, offset = uint(offset), offset + 4
    return align(offset, 8), count


def write_strain_bag(names: list[str], blocks: Iterable[tuple[np.ndarray, np.ndarray]], out: str | Path,
                     topic: str, metadata: Callable[[], dict]) -> tuple[Path, int]:
    """Write JointState samples (name = channels, position = strain) to a new MCAP bag; return (path, count).

    blocks yields (t [s] (n,), strain (n, channels)); metadata() is called after the last block, so it
    can report what the blocks saw. Written in a temporary folder and moved into place only when
    complete: any exception (from the blocks too) leaves nothing behind.
    """
    out = Path(out)
    if out.exists():
        raise MeasuredDataError(out, "already exists; choose another --out")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".import-", dir=out.parent))
    except OSError as exc:  # a place the bag cannot go: bad input, before any work
        raise MeasuredDataError(out, f"cannot create a bag here: {exc.strerror or exc}") from exc
    bag = tmp / "bag"
    count = 0
    try:
        writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            conn = writer.add_connection(topic, JOINT_STATE, typestore=TYPESTORE)
            template = JointStateTemplate(names)
            bulk = bulk_capable(writer)
            for t, strain in blocks:
                stamps = np.round(np.asarray(t) * 1e9).astype(np.int64)
                rows = np.ascontiguousarray(strain, dtype=np.float64)
                if bulk:
                    write_block(writer, conn, stamps, template.messages(stamps, rows))
                else:
                    for ns, row in zip(stamps.tolist(), rows, strict=True):
                        writer.write(conn, ns, template.message(ns, row))
                count += len(stamps)
            writer.set_custom_data(META_KEY, json.dumps(metadata(), allow_nan=False))
        finally:
            writer.close()
        bag.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out, count


def write_recording(rec: Recording, out: str | Path, topic: str) -> Path:
    """A whole in-memory recording as a strain bag (see write_strain_bag)."""
    return write_strain_bag(rec.names, [(rec.t, rec.strain)], out, topic, lambda: {
        "names": rec.names, "positions_m": rec.positions_m, "z_m": rec.z_m, "source": rec.source})[0]


def _values(msg: object, msgtype: str, field: str) -> np.ndarray:
    if msgtype == JOINT_STATE:
        return np.asarray(getattr(msg, field), dtype=float)
    if msgtype in SCALARS:
        return np.array([float(msg.data)])
    if msgtype in ARRAYS:
        return np.asarray(msg.data, dtype=float)
    fields = {f.name: f for f in msg.fields}
    if field not in fields:
        raise KeyError(field)
    f = fields[field]
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    dtype = np.dtype(PC2_DTYPES[f.datatype]).newbyteorder(">" if msg.is_bigendian else "<")
    return raw[:, f.offset:f.offset + dtype.itemsize].copy().view(dtype).ravel().astype(float)


def _names(msg: object, msgtype: str, n: int, topic: str) -> list[str]:
    if msgtype == JOINT_STATE and len(msg.name) == n:
        return list(msg.name)
    if msgtype in ARRAYS and msg.layout.dim and msg.layout.dim[0].label and n == 1:
        return [msg.layout.dim[0].label]
    base = topic.strip("/").replace("/", "_")
    return [base] if n == 1 else [f"{base}_{i}" for i in range(n)]


def read_strain(bag: str | Path, topic: str | None = None, field: str = "position",
                channels: list[str] | None = None, window_s: tuple[float, float] | None = None) -> Recording:
    """Strain samples of one topic of a rosbag2 bag (sqlite3 or MCAP, any distribution rosbags reads).

    topic None picks the only topic of a supported type. field: JointState position/velocity/effort, or a
    PointCloud2 field name (one value per point); ignored for Float32/64 and their MultiArrays.
    channels keeps only those names; window_s keeps (start, end) [s] after the bag's first message. Only
    what is kept is held in memory (8 bytes a value), so a long campaign's bag can be compared in part.
    t of the result counts from the bag's first message, so a window keeps its place in time.
    """
    bag = Path(bag)
    if not bag.exists():
        raise MeasuredDataError(bag, "no such bag")
    with tempfile.TemporaryDirectory() as tmp:
        path = bag
        if bag.is_dir() and bag.suffix == ".bag":  # rosbags takes '*.bag' for ROS 1: read via a plain name
            path = Path(tmp) / "bag"
            path.symlink_to(bag.resolve())
        try:
            reader = AnyReader([path], default_typestore=TYPESTORE)
            reader.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises several types for unreadable bags
            raise MeasuredDataError(bag, f"not a readable rosbag2 bag ({exc})") from exc
        try:
            _refuse_unfinished_run(reader, bag)
            return _read(reader, bag, topic, field, channels, window_s)
        finally:
            reader.close()


def _refuse_unfinished_run(reader: AnyReader, bag: Path) -> None:
    """Refuse a sim_node bag (it records `_sim/step`) without the `_sim/end` that closes a finished run: a
    participant died or the run was interrupted, so its strain stops part-way through the passage."""
    topics = {c.topic for c in reader.connections}
    steps = sorted(t for t in topics if t.endswith("_sim/step"))
    if steps and not any(t.endswith("_sim/end") for t in topics):
        raise MeasuredDataError(bag, f"a sim_node run that stopped before its end (no _sim/end beside {steps[0]}; "
                                     f"it ends at sim time {reader.end_time * 1e-9:.3g} s): its strain is part of "
                                     f"a passage; rerun it")


def _topic(reader: AnyReader, bag: Path, topic: str | None) -> str:
    usable = {c.topic: c.msgtype for c in reader.connections if c.msgtype in SUPPORTED}
    if topic is None:
        if len(usable) != 1:
            found = ", ".join(sorted(usable)) or "none"
            raise MeasuredDataError(bag, f"{len(usable)} strain-like topics ({found}): name one with topic")
        return next(iter(usable))
    if topic not in {c.topic for c in reader.connections}:
        have = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)) or "no topics"
        raise MeasuredDataError(bag, f"no topic {topic}; the bag has {have}")
    if topic not in usable:
        raise MeasuredDataError(bag, f"topic {topic} is not a supported type ({', '.join(SUPPORTED)})")
    return topic


class _Columns:
    """Growing (n, k) storage: one array of a known capacity, else fixed chunks; no per-sample objects."""

    CHUNK = 65536

    def __init__(self, k: int, dtype: type = np.float64, capacity: int | None = None) -> None:
        self.k, self.dtype, self.full, self.n = k, dtype, [], 0
        self.size = capacity or self.CHUNK
        self.current = np.empty((self.size, k), dtype=dtype)

    def add(self, row: np.ndarray | int) -> None:
        if self.n == self.size:
            self.full.append(self.current)
            self.size, self.n = self.CHUNK, 0
            self.current = np.empty((self.CHUNK, self.k), dtype=self.dtype)
        self.current[self.n] = row
        self.n += 1

    def array(self) -> np.ndarray:
        """The rows added, (n, k): a view when they fit the first array (no copy of a long record)."""
        if not self.full:
            return self.current[:self.n]
        return np.concatenate([*self.full, self.current[:self.n]])


def _read(reader: AnyReader, bag: Path, topic: str | None, field: str, channels: list[str] | None,
          window_s: tuple[float, float] | None) -> Recording:
    topic = _topic(reader, bag, topic)
    conns = [c for c in reader.connections if c.topic == topic]
    start = stop = None
    if window_s is not None:
        start = reader.start_time + int(round(window_s[0] * 1e9))
        stop = reader.start_time + int(round(window_s[1] * 1e9)) + 1
    capacity = sum(c.msgcount for c in conns) if window_s is None else None  # a window: unknown, grow
    stamps, values, names, keep = _Columns(1, np.int64, capacity), None, None, None
    same = None  # the first JointState's layout: messages alike but for stamp and positions skip deserializing
    for conn, ts, raw in reader.messages(connections=conns, start=start, stop=stop):
        if same is not None and same.matches(raw):
            stamps.add(same.stamp_ns(raw))
            values.add(same.positions(raw)[keep])
            continue
        msg = reader.deserialize(raw, conn.msgtype)
        try:
            vals = _values(msg, conn.msgtype, field)
        except (KeyError, AttributeError) as exc:
            raise MeasuredDataError(bag, f"{topic} has no field {field!r}") from exc
        if names is None:
            names = _names(msg, conn.msgtype, len(vals), topic)
            if len(vals) == 0:
                raise MeasuredDataError(bag, f"{topic}: field {field!r} is empty (import_strain bags carry "
                                             f"strain in 'position')")
            keep = _keep(bag, names, channels)
            values = _Columns(len(keep), np.float64, capacity)
            if conn.msgtype == JOINT_STATE and field == "position":
                same = SameLayout.of(bytes(raw), vals)
        if len(vals) != len(names):
            raise MeasuredDataError(bag, f"topic {topic}: messages carry different numbers of values "
                                         f"({len(vals)}, first {len(names)})")
        stamp = getattr(getattr(msg, "header", None), "stamp", None)
        stamps.add(stamp.sec * 10**9 + stamp.nanosec if stamp is not None else ts)
        values.add(vals[keep])
    if names is None:
        where = f" in the window {window_s[0]:g}..{window_s[1]:g} s" if window_s else ""
        raise MeasuredDataError(bag, f"topic {topic} has no messages{where}")
    ns, strain = stamps.array()[:, 0], values.array()
    del stamps, values
    if (np.diff(ns) < 0).any():  # sorted already in nearly every bag: no second copy then
        order = np.argsort(ns, kind="stable")
        ns, strain = ns[order], strain[order]
    meta = _metadata(bag)
    # header stamps equal log times in this package's bags: a window keeps its place on the bag's time axis
    t0 = reader.start_time if window_s is not None else ns[0]
    positions, z = (meta.get(key, []) for key in ("positions_m", "z_m"))
    if len(positions) == len(names):
        positions = [positions[k] for k in keep]
    if len(z) == len(names):
        z = [z[k] for k in keep]
    ns -= t0  # in place, in integers: epoch stamps keep their ns
    return Recording(t=ns * 1e-9, strain=strain, names=[names[k] for k in keep],
                     positions_m=positions, z_m=z, source=str(bag), metadata=meta)


def _keep(bag: Path, names: list[str], channels: list[str] | None) -> list[int]:
    if channels is None:
        return list(range(len(names)))
    missing = [c for c in channels if c not in names]
    if missing:
        raise MeasuredDataError(bag, f"no channel {', '.join(missing)}; channels are {', '.join(names)}")
    return [names.index(c) for c in channels]


def _metadata(bag: Path) -> dict:
    meta = bag / "metadata.yaml" if bag.is_dir() else bag.parent / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return json.loads((info.get("custom_data") or {}).get(META_KEY, "{}"))
    except (OSError, KeyError, TypeError, ValueError):
        return {}
