"""Fixtures shared by the physics tests."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import pytest


@pytest.fixture
def mujoco_log() -> Iterator[list[str]]:
    """Collect MuJoCo's own warning messages (and keep them out of MUJOCO_LOG.TXT)."""
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)
