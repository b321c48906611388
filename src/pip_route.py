"""The data files of the workspace's ament_python packages, for their ``setup.py`` (each runs this
file with ``runpy.run_path``; it is no package and installs nothing itself).

colcon installs a package's ``data_files`` and puts its console scripts in ``lib/<pkg>`` (setup.cfg).
The pip route (``pip install -e src/<pkg>``, as scripts/bootstrap.sh does) needs two additions:

* setuptools' ``editable_wheel`` installs ``data_files`` only if the distribution ``has_data()`` (it
  has ``has_data_files()``): without it the ament index, ``share/<pkg>`` and ``lib/<pkg>`` are missing;
* pip ignores setup.cfg's script directory and uses ``bin/``: ``<prefix>/lib/<pkg>/<exe>`` sh wrappers
  (of the console scripts' modules) let ``ros2 run`` find the nodes.
"""

from __future__ import annotations

import os
import sys


def data_files(package_name: str, executables: dict[str, str] | None = None, extra=()) -> list:
    """The package's ``data_files``: its ament index entry and package.xml, ``extra`` (``(directory,
    files)`` pairs), and on the pip route the ``lib/<pkg>`` wrappers of ``executables`` (name ->
    module); also makes an editable install install them (see the module docstring)."""
    files = [
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        *extra,
    ]
    if "editable_wheel" in sys.argv:
        from setuptools.dist import Distribution

        Distribution.has_data = Distribution.has_data_files
    if executables and {"bdist_wheel", "editable_wheel"} & set(sys.argv):
        os.makedirs("build/lib_wrappers", exist_ok=True)
        for exe, module in executables.items():
            with open("build/lib_wrappers/" + exe, "w") as f:
                f.write(
                    '#!/bin/sh\nprefix=$(cd "$(dirname "$0")/../.." && pwd)\n'
                    f'[ -x "$prefix/bin/python3" ] && exec "$prefix/bin/python3" -m {module} "$@"\n'
                    f'exec python3 -m {module} "$@"\n'
                )
            os.chmod("build/lib_wrappers/" + exe, 0o755)
        files.append(("lib/" + package_name, ["build/lib_wrappers/" + e for e in executables]))
    return files
