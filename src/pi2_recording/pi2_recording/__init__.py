"""pi2_recording: the run recordings -- rosbag2-compatible MCAP files -- and the recorder node.

Modules: :mod:`.schema` (message definitions, type hashes, topic names as rosbag2 stores them),
:mod:`.qos_yaml` (the QoS serializer: ``offered_qos_profiles``), :mod:`.writer` (:class:`BagWriter`),
:mod:`.reader` (metadata and raw messages, also of unfinished files), :mod:`.recovery` (a file whose
writer died), :mod:`.format` (what a recording of a run holds: metadata keys, topics, QoS),
:mod:`.session` (one recording's bookkeeping), :mod:`.parameter_services` (every node's parameters,
read through the parameter services) and :mod:`.recorder_node` (the ``recorder`` executable).  No
module but the recorder and its parameter services imports rclpy.
"""

from __future__ import annotations

from .qos_yaml import INFINITE_DURATION, normalize_qos, qos_profile_to_dict, qos_profiles_yaml
from .reader import MCAP_MAGIC, NotMcapError, is_finalized, iter_raw, read_metadata
from .recovery import RecoveryReport, recover
from .schema import (
    MessageDefinitionNotFound,
    default_share_dirs,
    message_definition,
    normalize_topic,
    normalize_type_name,
    type_description_hash,
)
from .writer import BagWriter

__all__ = [
    "BagWriter",
    "INFINITE_DURATION",
    "MCAP_MAGIC",
    "MessageDefinitionNotFound",
    "NotMcapError",
    "RecoveryReport",
    "default_share_dirs",
    "is_finalized",
    "iter_raw",
    "message_definition",
    "normalize_qos",
    "normalize_topic",
    "normalize_type_name",
    "qos_profile_to_dict",
    "qos_profiles_yaml",
    "read_metadata",
    "recover",
    "type_description_hash",
]
