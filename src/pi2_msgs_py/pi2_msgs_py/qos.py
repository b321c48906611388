"""rclpy QoS profiles of the project (their rosbag2 ``offered_qos_profiles`` form is written by
``pi2_recording.qos_yaml``, the one QoS serializer).

* ``LATCHED``: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST depth 1 -- late joiners get the last message.
  Subscribers must also be RELIABLE + TRANSIENT_LOCAL to get it.
* ``WORK``: RELIABLE, VOLATILE, KEEP_ALL -- nothing is dropped when a subscriber is slow
  (KEEP_LAST lost messages under load in measurements here).

These objects are shared: copy them (``QoSProfile(**...)``) rather than mutating them.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .topics import Topic

__all__ = ["LATCHED", "WORK", "PROFILES", "qos_for"]

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
WORK = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

PROFILES: dict[str, QoSProfile] = {"LATCHED": LATCHED, "WORK": WORK}


def qos_for(topic: Topic | str) -> QoSProfile:
    """The profile of a :class:`~pi2_msgs_py.topics.Topic` (or a profile name)."""
    return PROFILES[topic.qos if isinstance(topic, Topic) else topic]
