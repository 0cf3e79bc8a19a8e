from glob import glob

from setuptools import find_packages, setup

package_name = "dob_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Precision landing maintainers",
    maintainer_email="maintainers@precision-landing.invalid",
    description="DOB altitude/attitude controller, reference filter and baseline PID",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dob_controller_node = dob_controller.node:main",
        ],
    },
)
