"""Fixtures of the model tests; makes ``model_testlib`` importable under --import-mode=importlib."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cdpr_model import RobotModel  # noqa: E402


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()
