import os
import runpy

from setuptools import find_packages, setup

package_name = "robot_model"

# the data files, and the pip route's additions, of every package of the workspace: ../pip_route.py
_data_files = runpy.run_path(os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", "pip_route.py"))[
    "data_files"
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=_data_files(package_name),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="One robot description (MJCF or URDF): joints, limits, frames, the MuJoCo model, kinematics.",
    license="Apache-2.0",
)
