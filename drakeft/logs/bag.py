"""ROS bags of ``sensor_msgs/JointState`` messages (ROS 1 ``.bag``, ROS 2
``.db3``/MCAP or a bag folder), through the optional ``rosbags`` package.

Layer: numerics (no pydrake).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drakeft.logs.joint_log import JointLog, LogError
from drakeft.logs.rows import clean_rows

_JOINT_STATE = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")


def _rosbags():
    try:
        import rosbags  # noqa: F401
    except ImportError as err:
        raise LogError(
            "reading ROS bags needs the 'rosbags' package: pip install drakeft[logs]"
        ) from err


def read_bag(
    path: str | Path, topic: str | None = None, joint_names: Sequence[str] = ()
) -> JointLog:
    """Reads sensor_msgs/JointState messages of a ROS 1 or ROS 2 bag.

    Args:
        path: a ROS 1 ``.bag``, a ROS 2 bag folder, or its ``.db3`` / ``.mcap``.
        topic: the JointState topic; default: the bag's only JointState topic.
        joint_names: the joints to read, in this order; default (or if the
            first message lacks one of them, e.g. names that differ by a
            prefix): those of the first message. Messages that lack one of
            them, or whose position or effort has the wrong length, are removed
            and counted.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    path = Path(path)
    bag = path
    if path.is_file() and path.suffix in (".db3", ".mcap"):
        bag = path.parent  # rosbags opens the folder with metadata.yaml
        if not (bag / "metadata.yaml").is_file():
            raise LogError(f"{path}: a ROS 2 bag file without metadata.yaml beside")
    try:
        reader = AnyReader([bag])
        reader.open()
    except Exception as err:  # rosbags raises its own types per format
        raise LogError(f"{path}: not a readable ROS bag ({err})") from err
    try:
        states = [c for c in reader.connections if c.msgtype in _JOINT_STATE]
        if topic is not None:
            states = [c for c in states if c.topic == topic]
        topics = sorted({c.topic for c in states})
        if len(topics) != 1:
            have = sorted({(c.topic, c.msgtype) for c in reader.connections})
            raise LogError(
                f"{path}: needs exactly one sensor_msgs/JointState topic"
                f"{'' if topic is None else f' named {topic}'}, found {topics} "
                f"among {have}"
            )
        t, q, v, tau = [], [], [], []
        names = tuple(joint_names)
        bad = 0
        no_velocity = 0
        for conn, stamp, raw in reader.messages(connections=states):
            msg = reader.deserialize(raw, conn.msgtype)
            msg_names = list(msg.name)
            if not names or (not t and not bad and not set(names) <= set(msg_names)):
                # the first message lacks a requested joint: read its joints
                # (map_joint_names then maps or refuses them, naming both sets)
                names = tuple(msg_names)
            try:
                cols = [msg_names.index(j) for j in names]
            except ValueError:
                bad += 1
                continue
            pos = np.asarray(msg.position, dtype=float)
            eff = np.asarray(msg.effort, dtype=float)
            vel = np.asarray(msg.velocity, dtype=float)
            if pos.size != len(msg_names) or eff.size != len(msg_names):
                bad += 1
                continue
            h = msg.header.stamp
            s = h.sec + 1e-9 * h.nanosec
            t.append(s if s > 0.0 else 1e-9 * stamp)
            q.append(pos[cols])
            tau.append(eff[cols])
            if vel.size == len(msg_names):
                v.append(vel[cols])
            else:
                v.append(np.full(len(cols), np.nan))
                no_velocity += 1
    finally:
        reader.close()
    if not t:
        raise LogError(f"{path}: no usable JointState messages on {topics[0]}")
    issues = []
    if bad:
        issues.append(
            f"removed {bad} messages without all joints {list(names)} or with "
            "position/effort of the wrong length"
        )
    velocity = np.array(v)
    if no_velocity == len(t):
        velocity = None  # no velocities recorded at all: not an error
    elif no_velocity:
        issues.append(f"{no_velocity} messages had no velocity (their rows removed)")
    return clean_rows(
        np.array(t),
        np.array(q),
        np.array(tau),
        v=velocity,
        joint_names=names,
        source=path.name,
        removed_rows=bad,
        issues=issues,
    )


def write_bag(
    log: JointLog,
    path: str | Path,
    topic: str = "/joint_states",
    storage: str = "sqlite3",
) -> None:
    """Writes ``log`` as sensor_msgs/JointState messages.

    Args:
        path: a new ROS 2 bag folder (storage "sqlite3" or "mcap") or, with
            storage "ros1", a new ``.bag`` file.
        topic: the topic name.
        storage: "sqlite3", "mcap" or "ros1".
    """
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    if storage not in ("sqlite3", "mcap", "ros1"):
        raise LogError(f"storage must be sqlite3, mcap or ros1, got {storage!r}")
    store = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.LATEST)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msgtype = "sensor_msgs/msg/JointState"
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        writer = Writer(Path(path))
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(Path(path), version=9, storage_plugin=plugin)
    empty = np.zeros(0)
    with writer:
        conn = writer.add_connection(topic, msgtype, typestore=store)
        for k in range(log.num_samples):
            ns = int(round(log.t[k] * 1e9))
            header_args = dict(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9))
            header_args["frame_id"] = ""
            if storage == "ros1":
                header_args["seq"] = k
            msg = JointState(
                header=Header(**header_args),
                name=list(log.joint_names),
                position=log.q[k].copy(),
                velocity=empty if log.v is None else log.v[k].copy(),
                effort=log.tau[k].copy(),
            )
            data = (
                store.serialize_ros1(msg, msgtype)
                if storage == "ros1"
                else store.serialize_cdr(msg, msgtype)
            )
            writer.write(conn, ns, data)
