from setuptools import find_packages, setup

package_name = "precland_common"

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
    maintainer="Precision landing maintainers",
    maintainer_email="maintainers@precision-landing.invalid",
    description="Shared core (rotations, validation, parameters, vehicle and camera models) and ROS glue",
    license="Apache-2.0",
)
