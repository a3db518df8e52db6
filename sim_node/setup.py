from setuptools import find_packages, setup

package_name = "sim_node"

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
    description="The simulated world for ccc",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim_node = sim_node.node:main"]},
)
