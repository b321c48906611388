"""Small robot models of the tests' own (unlike the package's planar arms): a 2-link arm standing up in
gravity (hinges about y, gravity along -z loads both), with no actuators, with motors, with position
servos, and with a gripper finger, a cart on a slide and a box on a free joint beside it; a URDF of the
same arm.  Each function returns the model's text; ``write(tmp_path, name, text)`` puts it in a file."""

from __future__ import annotations

from pathlib import Path

_LINKS = """
    <body name="upper" pos="0 0 0.1">
      <joint name="shoulder" range="-2.5 2.5"/>
      <geom fromto="0 0 0 0 0 0.3" mass="1.5"/>
      <body name="fore" pos="0 0 0.3">
        <joint name="elbow" range="-2.6 2.6" damping="0.2"/>
        <geom fromto="0 0 0 0 0 0.25" mass="0.8"/>
        {finger}
        <site name="hand" pos="0 0 0.25"/>
      </body>
    </body>"""

_FINGER = """<body name="finger" pos="0 0 0.25">
          <joint name="finger_slide" type="slide" axis="1 0 0" range="0 0.04" damping="1"/>
          <geom type="box" size="0.01 0.01 0.02" mass="0.05"/>
        </body>"""

_OBJECTS = """
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 -0.5" contype="1" conaffinity="1"/>
    <body name="cart" pos="0.6 0 -0.45">
      <joint name="cart_x" type="slide" axis="1 0 0" damping="0.5"/>
      <geom type="box" size="0.05 0.05 0.05" mass="0.5"/>
    </body>
    <body name="box" pos="-0.6 0 -0.45">
      <freejoint name="box_free"/>
      <geom type="box" size="0.05 0.05 0.05" mass="0.3" contype="1" conaffinity="1"/>
    </body>"""

_ACTUATORS = {
    "none": "",
    "motor": """
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="50" ctrlrange="-1 1"/>
    <motor name="elbow_motor" joint="elbow" gear="25" ctrlrange="-1 1"/>
  </actuator>""",
    "servo": """
  <actuator>
    <position name="shoulder_servo" joint="shoulder" kp="3000" kv="60" forcerange="-80 80"/>
    <position name="elbow_servo" joint="elbow" kp="1500" kv="30" forcerange="-40 40"/>
  </actuator>""",
    "gripper": """
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="50" ctrlrange="-1 1"/>
    <motor name="elbow_motor" joint="elbow" gear="25" ctrlrange="-1 1"/>
    <position name="finger_servo" joint="finger_slide" kp="200" kv="5" ctrlrange="0 0.04"/>
  </actuator>""",
}


def vertical_arm(actuators: str = "none", objects: bool = False) -> str:
    """A 2-link arm standing up in gravity; ``actuators``: none, motor, servo or gripper (motors and a
    position-servo finger); ``objects``: a floor, a cart on a slide joint and a box on a free joint."""
    finger = _FINGER if actuators == "gripper" else ""
    return f"""<mujoco model="vertical_{actuators}">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.3" armature="0.01"/>
    <geom type="capsule" size="0.03" contype="0" conaffinity="0"/>
  </default>
  <worldbody>{_OBJECTS if objects else ""}{_LINKS.format(finger=finger)}
  </worldbody>{_ACTUATORS[actuators]}
</mujoco>
"""


def vertical_urdf(mesh: str | None = None) -> str:
    """The same 2-link arm as a URDF, with velocity and effort limits, a fixed tool link and, with
    ``mesh``, a collision mesh of that file name on the upper link (and a visual one that is never there)."""
    visual = (
        f'<visual><geometry><mesh filename="package://nowhere/{mesh}"/></geometry></visual>'
        f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>'
        if mesh
        else ""
    )
    return f"""<?xml version="1.0"?>
<robot name="vertical_urdf">
  <link name="base"/>
  <link name="upper">
    {visual}
    <inertial><origin xyz="0 0 0.15"/><mass value="1.5"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.001"/></inertial>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <link name="fore">
    <inertial><origin xyz="0 0 0.125"/><mass value="0.8"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.0045" iyz="0" izz="0.0006"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="3.0"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="4.0"/>
    <dynamics damping="0.2"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <parent link="fore"/><child link="tool"/><origin xyz="0 0 0.25"/>
  </joint>
</robot>
"""


def write(directory: Path, name: str, text: str) -> Path:
    path = Path(directory) / name
    path.write_text(text)
    return path


def weak_arm_7dof() -> str:
    """The package's 7-DOF arm (sim_robot/models/arm_7dof.xml) with weak motors (torque = ctrl within
    a small ctrlrange, the effort interface saturates), no gravity, and a puck on two slide joints
    (puck_x, puck_y, no actuator) beside it: an arm nobody here tuned, whose joints lag far behind a
    fast movement and creep to rest long after its end."""
    import re

    text = (Path(__file__).resolve().parents[1] / "src/sim_robot/sim_robot/models/arm_7dof.xml").read_text()
    text = text.replace('gravity="0 0 -9.81"', 'gravity="0 0 0"')
    limits = (1.5, 2.0, 1.0, 1.0, 0.3, 0.3, 0.1)
    motors = "\n".join(
        f'    <motor name="motor_{j}" joint="joint_{j}" gear="1" forcelimited="false" ctrllimited="true" '
        f'ctrlrange="-{f} {f}"/>'
        for j, f in enumerate(limits, start=1)
    )
    text = re.sub(r"<actuator>.*</actuator>", "<actuator>\n" + motors + "\n  </actuator>", text, flags=re.S)
    puck = """    <body name="puck" pos="0.5 -0.4 0.05">
      <joint name="puck_x" type="slide" axis="1 0 0" damping="0.5" limited="false"/>
      <joint name="puck_y" type="slide" axis="0 1 0" damping="0.5" limited="false"/>
      <geom type="box" size="0.04 0.04 0.04" mass="0.3"/>
    </body>
  </worldbody>"""
    return text.replace("  </worldbody>", puck, 1).replace('model="arm_7dof"', 'model="weak_arm_7dof"')
