from setuptools import find_packages, setup

package_name = "ccc_studies"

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
    description="Studies, reports and the in-process harness of ccc, apart from the algorithms",
    license="Apache-2.0",
)
