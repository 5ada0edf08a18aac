"""rosbag2 (MCAP) recording of a planned motion, written with the ``rosbags`` library.

The messages are serialized by rclpy (CDR, exactly what ``ros2 bag record`` stores); ``rosbags``
writes the container, the schemas (message definitions of the ROS 2 Jazzy type store) and
``metadata.yaml``, so ``ros2 bag info``/``play`` and Foxglove open the result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rclpy.serialization import serialize_message
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

_ZERO = QosTime(0, 0)
_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)
_STREAM = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
              _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)


def msgtype_of(msg: Any) -> str:
    """ROS type name of an rclpy message, e.g. ``sensor_msgs/msg/JointState``."""
    mod = type(msg).__module__.split('.')
    return f'{mod[0]}/{mod[1]}/{type(msg).__name__}'


def write_bag(path: str | Path, messages: list[tuple[str, int, Any]],
              latched: set[str] = frozenset()) -> Path:
    """Write ``(topic, timestamp_ns, rclpy message)`` tuples to a new MCAP bag folder ``path``."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with Writer(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict[str, Any] = {}
        for topic, stamp, msg in messages:
            if topic not in conns:
                qos = _LATCHED if topic in latched else _STREAM
                conns[topic] = w.add_connection(topic, msgtype_of(msg), typestore=typestore,
                                                offered_qos_profiles=[qos])
            w.write(conns[topic], int(stamp), serialize_message(msg))
    return path
