"""Fixtures shared by every test folder."""

import os
from pathlib import Path

import pytest


@pytest.fixture
def screenshot_dir(tmp_path) -> Path:
    """Where browser tests save their screenshots: a temporary folder, so a test run never
    rewrites tracked files; ``TRAFFIC_RULES_SCREENSHOTS=docs/img`` refreshes the README's pictures."""
    target = os.environ.get("TRAFFIC_RULES_SCREENSHOTS")
    path = Path(target) if target else tmp_path
    path.mkdir(parents=True, exist_ok=True)
    return path
