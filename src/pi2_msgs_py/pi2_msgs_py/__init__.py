"""pi2_msgs_py: the contract -- the one place that knows topic names, QoS and how arrays become messages.

Only standard interfaces (std_msgs, trajectory_msgs, builtin_interfaces) are used, always sent as
pre-serialized little-endian CDR bytes built with numpy (``publisher.publish(bytes)``, subscriptions
with ``raw=True``). Modules: :mod:`.topics` (names, types, QoS names), :mod:`.qos` (rclpy profiles),
:mod:`.cdr` (raw CDR codecs), :mod:`.contract` (per-topic typed encode/decode with validation),
:mod:`.ros_io` (rclpy plumbing of the nodes).  Import the modules (``from pi2_msgs_py import
contract``); only :mod:`.qos` and :mod:`.ros_io` import rclpy.  The recordings are
``pi2_recording``'s.
"""
