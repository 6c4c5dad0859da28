"""Build script of the ament_python package cdpr_model (colcon / ros2 run layout)."""
import os
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "cdpr_model"
HERE = Path(__file__).resolve().parent

DATA_FILES = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
]


def _config_data_files() -> list[tuple[str, list[str]]]:
    """Every file of the top-level config/ tree -> share/cdpr_model/config/<same subdir>.

    Globbed at build time, so new robot/scenario/parameter files need a rebuild (make setup
    notices them).
    """
    config = HERE.parent.parent / "config"
    groups: dict[str, list[str]] = {}
    for path in sorted(config.rglob("*")):
        if path.is_file() and not path.name.startswith("."):
            subdir = path.parent.relative_to(config).as_posix()
            target = "/".join(part for part in ("share", PACKAGE, "config", subdir) if part != ".")
            # colcon wants paths relative to the package source directory.
            groups.setdefault(target, []).append(os.path.relpath(path, HERE))
    return sorted(groups.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=DATA_FILES + _config_data_files(),
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cdpr-afg maintainers",
    maintainer_email="maintainers@cdpr-afg.example.org",
    description="ROS-free core of the cdpr-afg suite",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "model_node = cdpr_model.model_node:main",
            "workspace_map = cdpr_model.workspace_map:main",
        ],
    },
)
