"""Build script of the ament_python package cdpr_planner (colcon / ros2 run layout)."""
from setuptools import find_packages, setup

PACKAGE = "cdpr_planner"

DATA_FILES = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["py.typed"]},      # typed (PEP 561): mypy checks users of the library
    data_files=DATA_FILES,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cdpr-afg maintainers",
    maintainer_email="maintainers@cdpr-afg.example.org",
    description="AFG-RRT* path planner for CDPRs (adaptive Gaussian sampling, kinematic-stability transition law, RRT*), shortcut + spline post-processing and time parameterization into cable-length trajectories",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner_node = cdpr_planner.planner_node:main",
        ],
    },
)
