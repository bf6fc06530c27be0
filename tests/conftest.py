"""Shared fixtures (the helpers behind them live in support.py)."""

from __future__ import annotations

import pytest
from support import make_world


@pytest.fixture
def room():
    return make_world()
