from setuptools import find_packages, setup

package_name = "ccc_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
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
            "ccc = ccc_ros.cli.main:main",
        ],
    },
)
