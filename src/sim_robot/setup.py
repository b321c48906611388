import os
import runpy

from setuptools import find_packages, setup

package_name = "sim_robot"
executables = {"sim_arm": "sim_robot.sim_arm_node"}

# the data files, and the pip route's additions, of every package of the workspace: ../pip_route.py
_data_files = runpy.run_path(os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", "pip_route.py"))[
    "data_files"
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["models/*.xml", "models/*.urdf"]},
    data_files=_data_files(
        package_name,
        executables,
        extra=[
            (
                "share/" + package_name + "/models",
                [
                    "sim_robot/models/arm_2dof.xml",
                    "sim_robot/models/arm_3dof.xml",
                    "sim_robot/models/arm_7dof.xml",
                    "sim_robot/models/arm_7dof.urdf",
                ],
            ),
        ],
    ),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="A MuJoCo-simulated arm with the interfaces of a ros2_control robot.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{e} = {m}:main" for e, m in executables.items()]},
)
