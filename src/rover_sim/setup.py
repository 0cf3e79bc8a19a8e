from glob import glob

from setuptools import find_packages, setup

package_name = "rover_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/profiles", glob("config/profiles/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Precision landing maintainers",
    maintainer_email="maintainers@precision-landing.invalid",
    description="Quadcopter + rover simulator, sensors and lockstep clock",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rover_sim_node = rover_sim.node:main",
        ],
    },
)
