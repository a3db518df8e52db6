import os
import re
from glob import glob

from setuptools import find_packages, setup

package_name = "ccc_ros"
# The data the commands read (scenarios, head-vehicle profiles) lives beside the packages in the repository;
# it is installed to share/ccc_ros/ with the same relative layout, so a scenario's ../bags/profiles/... path
# resolves there too (ccc_ros.paths). colcon wants the sources relative to this package's folder (it links
# them into the build folder for --symlink-install), whatever the folder this file is run from.
HERE = os.path.dirname(os.path.realpath(__file__))
with open(os.path.join(HERE, "package.xml")) as f:
    VERSION = re.search(r"<version>\s*([^<\s]+)", f.read()).group(1)   # one version: package.xml's


def repo_files(pattern):
    """The repository's files matching ``pattern`` (relative to the repository root), relative to HERE."""
    return sorted(os.path.relpath(p, HERE) for p in glob(os.path.join(HERE, "..", pattern)))


setup(
    name=package_name,
    version=VERSION,
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/scenarios", repo_files("scenarios/*.yaml")),
        ("share/" + package_name + "/bags/profiles", repo_files("bags/profiles/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ccc team",
    maintainer_email="ccc@example.com",
    description="Connected Cruise Control for heavy-duty trucks",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planning_node = ccc_ros.nodes.planning_node:main",
            "execution_node = ccc_ros.nodes.execution_node:main",
            "recorder_node = ccc_ros.nodes.recorder_node:main",
            "perception_node = ccc_ros.nodes.perception_node:main",
            "foxglove_node = ccc_ros.nodes.foxglove_node:main",
            "player_node = ccc_ros.bag.player:main",
            "graph_process = ccc_ros.nodes.composition:main",
            "ccc = ccc_ros.cli.main:main",
        ],
    },
)
