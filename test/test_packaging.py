"""The workspace layout: colcon build, the pip route (.venv), and the package manifests."""

import os
import sys
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pytest
from conftest import PACKAGES  # the workspace's packages, in bootstrap order (one list)

EXECUTABLES = {  # package -> {executable: module that the console script and the wrapper run}
    "dmp_executor": {"executor": "dmp_executor.executor_node", "robot_executor": "dmp_executor.robot_executor_node"},
    "sim_robot": {"sim_arm": "sim_robot.sim_arm_node"},
    "pi2_learner": {"learner": "pi2_learner.learner_node", "coordinator": "pi2_learner.coordinator_node"},
    "pi2_recording": {"recorder": "pi2_recording.recorder_node"},
}
# exec_depend keys that are not ROS packages -> the module that provides them
PYTHON_DEPS = {
    "python3-numpy": "numpy",
    "python3-yaml": "yaml",
    "python3-matplotlib": "matplotlib",
    "python3-cma-pip": "cma",
    "python3-mujoco-pip": "mujoco",
}


def manifest(repo_root, pkg):
    return ET.parse(repo_root / "src" / pkg / "package.xml").getroot()


def assert_ament_layout(prefix, pkg):
    prefix = Path(prefix)
    assert (prefix / "share/ament_index/resource_index/packages" / pkg).is_file()
    assert (prefix / "share" / pkg / "package.xml").is_file()
    for exe in EXECUTABLES.get(pkg, {}):
        path = prefix / "lib" / pkg / exe
        assert path.is_file(), f"{path} missing"
        assert os.access(path, os.X_OK), f"{path} not executable"


@pytest.mark.slow
def test_colcon_build(colcon_build):
    """The session's one colcon build of the workspace (conftest; test_colcon_run.py runs it)."""
    proc, base = colcon_build
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    for pkg in PACKAGES:
        assert_ament_layout(base / "install" / pkg, pkg)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_pip_route_installs_ament_layout(pkg, monkeypatch):
    assert_ament_layout(sys.prefix, pkg)
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    assert Path(get_package_prefix(pkg)) == Path(sys.prefix)
    assert Path(get_package_share_directory(pkg), "package.xml").is_file()


@pytest.mark.parametrize("pkg", sorted(EXECUTABLES))
def test_pip_route_wrappers_match_console_scripts(pkg):
    """lib/<pkg>/<exe> (for ros2 run) runs the module of the console script of the same name."""
    scripts = {ep.name: ep.value for ep in metadata.distribution(pkg).entry_points if ep.group == "console_scripts"}
    assert scripts == {exe: f"{mod}:main" for exe, mod in EXECUTABLES[pkg].items()}
    for exe, mod in EXECUTABLES[pkg].items():
        text = (Path(sys.prefix) / "lib" / pkg / exe).read_text()
        assert text.startswith("#!/bin/sh\n")
        assert f'-m {mod} "$@"' in text


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml(pkg, repo_root):
    root = manifest(repo_root, pkg)
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"
    for tag in ("version", "description", "maintainer", "license"):
        assert (root.findtext(tag) or "").strip(), f"<{tag}> missing"
    assert (repo_root / "src" / pkg / "resource" / pkg).is_file()
    for dep in (e.text.strip() for e in root.findall("exec_depend")):
        if dep in PACKAGES:  # ours: must exist in the workspace
            assert manifest(repo_root, dep).findtext("name") == dep
        else:  # external: must be importable here
            module = PYTHON_DEPS.get(dep, dep)
            __import__(module)


def test_package_xml_catkin_pkg_valid(repo_root):
    """colcon-ros reads the manifests with catkin_pkg, which validates them."""
    from catkin_pkg.package import parse_package

    for pkg in PACKAGES:
        package = parse_package(str(repo_root / "src" / pkg / "package.xml"))
        assert package.name == pkg and package.package_format == 3
