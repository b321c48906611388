"""pi2_msgs_py: the contract -- the one place that knows topic names, QoS and how arrays become messages.

Only standard interfaces (std_msgs, trajectory_msgs, builtin_interfaces) are used, always sent as
pre-serialized little-endian CDR bytes built with numpy (``publisher.publish(bytes)``, subscriptions
with ``raw=True``). Modules: :mod:`.topics` (names, types, QoS names), :mod:`.qos` (rclpy profiles),
:mod:`.cdr` (raw CDR codecs), :mod:`.ids` (message ids, :class:`~.ids.MessageError`), :mod:`.layouts`
(the Float64MultiArray layouts and the checks the codecs share), the typed encode/decode with validation
of each topic (its ``Topic.codec``): :mod:`.iteration_msgs`, :mod:`.work_msgs`, :mod:`.trajectories`,
:mod:`.report_msgs`, :mod:`.run_status`, :mod:`.robot_msgs`; :mod:`.ros_io` (rclpy plumbing of the
nodes).  Import the modules or their names (``from pi2_msgs_py.iteration_msgs import
decode_rollouts``); only :mod:`.qos` and :mod:`.ros_io` import rclpy.  The recordings are
``pi2_recording``'s.
"""
