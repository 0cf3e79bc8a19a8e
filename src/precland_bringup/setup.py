from glob import glob

from setuptools import find_packages, setup

package_name = "precland_bringup"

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
    description="The landing system: start script, closed loop, campaign, recorder, report",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "landing_run = precland_bringup.landing_run:main",
            "campaign = precland_bringup.campaign:main",
            "tune = precland_bringup.tune:main",
            "report = precland_bringup.report:main",
            "camera_time_offset = precland_bringup.camera_time_offset:main",
        ],
    },
)
