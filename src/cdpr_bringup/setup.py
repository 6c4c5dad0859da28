"""Build script of the ament_python package cdpr_bringup (colcon / ros2 run layout)."""
from setuptools import find_packages, setup

PACKAGE = "cdpr_bringup"

DATA_FILES = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    ("share/" + PACKAGE + "/launch", ["launch/cdpr.launch.py"]),   # ros2 launch (real Jazzy installs)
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
    description="Start-up, recording, replay and review of the cdpr-afg suite (no algorithms here).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bringup = cdpr_bringup.bringup:main",
            "recorder_node = cdpr_bringup.recorder_node:main",
            "cdpr-replay = cdpr_bringup.replay:main",
            "cdpr-review = cdpr_bringup.review:main",
            "cdpr-go = cdpr_bringup.go:main",
            "demo = cdpr_bringup.demo:main",
            "viz_node = cdpr_bringup.viz_node:main",
        ],
    },
)
