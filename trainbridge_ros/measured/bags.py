"""Strain bags: write this package's format; read the strain of many message types from any rosbag2 bag."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .recording import MeasuredDataError, Recording

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"
SCALARS = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")
ARRAYS = ("std_msgs/msg/Float32MultiArray", "std_msgs/msg/Float64MultiArray")
CLOUD = "sensor_msgs/msg/PointCloud2"
SUPPORTED = (JOINT_STATE, CLOUD, *SCALARS, *ARRAYS)
META_KEY = "trainbridge_ros.gauges"
PC2_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def write_strain_bag(rec: Recording, out: str | Path, topic: str) -> Path:
    """JointState per sample (name = channels, position = strain); written to a temporary folder and
    moved into place only when complete, so a failure leaves nothing half-written."""
    out = Path(out)
    if out.exists():
        raise MeasuredDataError(out, "already exists; choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".import-", dir=out.parent))
    bag = tmp / "bag"
    try:
        writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            conn = writer.add_connection(topic, JOINT_STATE, typestore=TYPESTORE)
            writer.set_custom_data(META_KEY, json.dumps({"names": rec.names, "positions_m": rec.positions_m,
                                                         "z_m": rec.z_m, "source": rec.source}))
            cls = TYPESTORE.types[JOINT_STATE]
            header_cls = TYPESTORE.types["std_msgs/msg/Header"]
            time_cls = TYPESTORE.types["builtin_interfaces/msg/Time"]
            empty = np.zeros(0)
            for t, row in zip(rec.t, rec.strain, strict=True):
                ns = int(round(t * 1e9))
                msg = cls(header=header_cls(stamp=time_cls(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="measured"),
                          name=rec.names, position=np.asarray(row, dtype=float), velocity=empty, effort=empty)
                writer.write(conn, ns, TYPESTORE.serialize_cdr(msg, JOINT_STATE))
        finally:
            writer.close()
        bag.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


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


def read_strain(bag: str | Path, topic: str | None = None, field: str = "position") -> Recording:
    """Strain samples of one topic of a rosbag2 bag (sqlite3 or MCAP, any distribution rosbags reads).

    topic None picks the only topic of a supported type. field: JointState position/velocity/effort, or a
    PointCloud2 field name (one value per point); ignored for Float32/64 and their MultiArrays.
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
        return _read(reader, bag, topic, field)


def _read(reader: AnyReader, bag: Path, topic: str | None, field: str) -> Recording:
    try:
        usable = {c.topic: c.msgtype for c in reader.connections if c.msgtype in SUPPORTED}
        if topic is None:
            if len(usable) != 1:
                found = ", ".join(sorted(usable)) or "none"
                raise MeasuredDataError(bag, f"{len(usable)} strain-like topics ({found}): name one with topic")
            topic = next(iter(usable))
        if topic not in {c.topic for c in reader.connections}:
            have = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)) or "no topics"
            raise MeasuredDataError(bag, f"no topic {topic}; the bag has {have}")
        if topic not in usable:
            raise MeasuredDataError(bag, f"topic {topic} is not a supported type ({', '.join(SUPPORTED)})")
        conns = [c for c in reader.connections if c.topic == topic]
        t, rows, names = [], [], None
        for conn, ts, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            try:
                vals = _values(msg, conn.msgtype, field)
            except (KeyError, AttributeError) as exc:
                raise MeasuredDataError(bag, f"{topic} has no field {field!r}") from exc
            stamp = getattr(getattr(msg, "header", None), "stamp", None)
            t.append(stamp.sec + stamp.nanosec * 1e-9 if stamp is not None else ts * 1e-9)
            rows.append(vals)
            names = names or _names(msg, conn.msgtype, len(vals), topic)
        if not rows:
            raise MeasuredDataError(bag, f"topic {topic} has no messages")
        if len({len(r) for r in rows}) != 1:
            raise MeasuredDataError(bag, f"topic {topic}: messages carry different numbers of values")
        meta = _metadata(bag)
    finally:
        reader.close()
    order = np.argsort(t, kind="stable")
    t_arr = np.array(t)[order]
    return Recording(t=t_arr - t_arr[0], strain=np.array(rows)[order], names=names or [],
                     positions_m=meta.get("positions_m", []), z_m=meta.get("z_m", []), source=str(bag))


def _metadata(bag: Path) -> dict:
    meta = bag / "metadata.yaml" if bag.is_dir() else bag.parent / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return json.loads((info.get("custom_data") or {}).get(META_KEY, "{}"))
    except (OSError, KeyError, TypeError, ValueError):
        return {}
