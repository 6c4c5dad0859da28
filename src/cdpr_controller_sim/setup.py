"""Build script of the ament_python package cdpr_controller_sim (colcon / ros2 run layout)."""
from setuptools import find_packages, setup

PACKAGE = "cdpr_controller_sim"

DATA_FILES = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=DATA_FILES,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cdpr-afg maintainers",
    maintainer_email="maintainers@cdpr-afg.example.org",
    description="Virtual prototype of the CDPR (6-DoF platform, winches, elastic cables) and a cable-length PID controller",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = cdpr_controller_sim.controller_node:main",
        ],
    },
)
