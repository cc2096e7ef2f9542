"""Shared fixtures: small hand-made plans with known geometry."""

from __future__ import annotations

import os
import tempfile

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
# certified episode lists computed by tests stay out of the user's cache, shared within one test session: with
# pytest-xdist (`bash scripts/run.sh test` runs two workers) every worker of the run uses the same folder, so a list
# one worker certified is a cache hit for the other (the cache's files are written atomically)
_xdist_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _xdist_run:
    _certified = os.path.join(tempfile.gettempdir(), f"firenav-certified-{_xdist_run}")
    os.makedirs(_certified, exist_ok=True)
    os.environ.setdefault("FIRENAV_CERTIFIED_CACHE", _certified)
else:
    os.environ.setdefault("FIRENAV_CERTIFIED_CACHE", tempfile.mkdtemp(prefix="firenav-certified-"))

import firenav  # noqa: E402

TWO_FLOOR_PLAN = """firenav-plan 1
name: two-floor
cell_m: 1.0
floor 0
#########
#A..F..T#
#.......#
#^..#...E
#########
floor 1
#########
#T......#
#.......#
#v..#..TW
#########
"""


@pytest.fixture(scope="session")
def two_floor():
    return firenav.parse_plan(TWO_FLOOR_PLAN, "two-floor.plan")
