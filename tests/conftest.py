"""Shared fixtures and domain asserts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data").resolve()


@pytest.fixture
def shared_data() -> Path:
    """The real terrain files of ../shared/data (skips where the checkout has no shared/ beside it)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder not found at {SHARED_DATA}")
    return SHARED_DATA


def assert_angle_close(actual_rad, expected_rad, tol_deg, what="angle"):
    """Angles in radians agree within ``tol_deg`` degrees."""
    diff = np.degrees(np.asarray(actual_rad) - np.asarray(expected_rad))
    assert np.all(np.abs(diff) <= tol_deg), f"{what}: {np.degrees(actual_rad)} deg vs {np.degrees(expected_rad)} deg"
