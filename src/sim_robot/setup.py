import os
import sys

from setuptools import find_packages, setup

package_name = "sim_robot"
executables = {"sim_arm": "sim_robot.sim_arm_node"}

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
    (
        "share/" + package_name + "/models",
        [
            "sim_robot/models/arm_2dof.xml",
            "sim_robot/models/arm_3dof.xml",
            "sim_robot/models/arm_7dof.xml",
            "sim_robot/models/arm_7dof.urdf",
        ],
    ),
]
if "editable_wheel" in sys.argv:
    # pip install -e: setuptools' editable_wheel installs data_files only if the distribution has
    # has_data() (it has has_data_files()); without this the ament index and lib/ files are missing.
    from setuptools.dist import Distribution

    Distribution.has_data = Distribution.has_data_files
if {"bdist_wheel", "editable_wheel"} & set(sys.argv):
    # pip route (colcon puts console scripts in lib/<pkg> through setup.cfg; pip ignores that and uses
    # bin/): also install <prefix>/lib/<pkg>/<exe> sh wrappers so that `ros2 run` finds the nodes.
    os.makedirs("build/lib_wrappers", exist_ok=True)
    for exe, module in executables.items():
        with open("build/lib_wrappers/" + exe, "w") as f:
            f.write(
                '#!/bin/sh\nprefix=$(cd "$(dirname "$0")/../.." && pwd)\n'
                f'[ -x "$prefix/bin/python3" ] && exec "$prefix/bin/python3" -m {module} "$@"\n'
                f'exec python3 -m {module} "$@"\n'
            )
        os.chmod("build/lib_wrappers/" + exe, 0o755)
    data_files.append(("lib/" + package_name, ["build/lib_wrappers/" + e for e in executables]))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["models/*.xml", "models/*.urdf"]},
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="A MuJoCo-simulated arm with the interfaces of a ros2_control robot.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{e} = {m}:main" for e, m in executables.items()]},
)
