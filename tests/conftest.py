import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture
def free_load_path():
    return ROOT / "scenarios" / "hydraulic_free_load.toml"


@pytest.fixture
def short(free_load_path):
    """The Fig. 5 scenario shortened to 1 s (fast enough for unit tests)."""
    import fluidamp

    return fluidamp.load_scenario(free_load_path).with_overrides({"duration": 1.0, "payload": []})
