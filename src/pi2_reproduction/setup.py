import sys

from setuptools import find_packages, setup

package_name = "pi2_reproduction"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]
if "editable_wheel" in sys.argv:
    # pip install -e: setuptools' editable_wheel installs data_files only if the distribution has
    # has_data() (it has has_data_files()); without this the ament index files are missing.
    from setuptools.dist import Distribution

    Distribution.has_data = Distribution.has_data_files

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="PI2 maintainers",
    maintainer_email="pi2-maintainers@example.com",
    description="The reproduction of the paper's experiment: runs, measures, claims, figures, report, sweep.",
    license="Apache-2.0",
)
