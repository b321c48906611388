import os
import sys

from setuptools import find_packages, setup

package_name = "pi2_learner"
executables = {
    "learner": "pi2_learner.learner_node",
    "coordinator": "pi2_learner.coordinator_node",
}

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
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
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="PI2, PIBB and CMA-ES learners of DMP parameters and their ROS 2 nodes.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{e} = {m}:main" for e, m in executables.items()]},
)
