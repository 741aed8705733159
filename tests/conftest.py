"""Fixtures shared by the test modules: the sample rooms, loaded once per session.

Shared fakes that worker processes must import by name (a stand-in run function, a planner
evaluator) live in plain support modules beside this file (`engine_fakes.py`, `planner_fakes.py`);
no test module imports another.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from occplan.model.room import Room, load_room

ROOMS_DIR = Path(__file__).resolve().parent.parent / "rooms"


@pytest.fixture(scope="session")
def rooms_dir() -> Path:
    """The repository's sample rooms (the same files ship inside the wheel)."""
    return ROOMS_DIR


@pytest.fixture(scope="session")
def paper_sim() -> Room:
    """The paper's simulation room, with the static occluder (section 5)."""
    return load_room(ROOMS_DIR / "paper-sim.toml")


@pytest.fixture(scope="session")
def paper_sim_open() -> Room:
    """The paper's simulation room without the static occluder (Figs. 10-12)."""
    return load_room(ROOMS_DIR / "paper-sim-open.toml")
