import os
import runpy

from setuptools import find_packages, setup

package_name = "dmp_executor"
executables = {"executor": "dmp_executor.executor_node", "robot_executor": "dmp_executor.robot_executor_node"}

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
    description="DMP integration, the PI2 paper cost functions and the ROS 2 rollout executor node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{e} = {m}:main" for e, m in executables.items()],
        # the costs a task file can name by task.cost (dmp_executor/cost_plugins.py); other
        # packages register theirs in the same group
        "dmp_executor.costs": [
            "via_point = dmp_executor.via_point_cost:ViaPointCost",
            "amplitude = dmp_executor.amplitude_cost:AmplitudeCost",
            "terms = dmp_executor.weighted_terms:WeightedTerms",
        ],
    },
)
