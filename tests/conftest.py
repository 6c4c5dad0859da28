"""Shared by every test: headless plotting and the repository root.

Unit tests (tests/unit) import the core packages from src/ (pytest.ini's ``pythonpath``) and
need no ROS. Integration tests (tests/integration) get their ROS harness from
tests/integration/conftest.py.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# Review/report code plots; CI has no display.
os.environ.setdefault("MPLBACKEND", "Agg")

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """Absolute path of the repository (the colcon workspace root)."""
    return REPO_ROOT
