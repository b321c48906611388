# How far one joint may stray from the trajectory's setpoint, per quantity.
# 0 leaves the controller's default in force; -1 removes any limit for that quantity.

string name             # the joint
float64 position        # rad (revolute) or m (prismatic)
float64 velocity        # rad/s or m/s
float64 acceleration    # rad/s^2 or m/s^2
