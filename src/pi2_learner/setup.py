import os
import runpy

from setuptools import find_packages, setup

package_name = "pi2_learner"
executables = {
    "learner": "pi2_learner.learner_node",
    "coordinator": "pi2_learner.coordinator_node",
}

# the data files, and the pip route's additions, of every package of the workspace: ../pip_route.py
_data_files = runpy.run_path(os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", "pip_route.py"))[
    "data_files"
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=_data_files(package_name, executables),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="PI2, PIBB and CMA-ES learners of DMP parameters and their ROS 2 nodes.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{e} = {m}:main" for e, m in executables.items()]},
)
