"""Shared fixtures: the default configuration, loaded once from config/defaults.toml."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from telehaptic.configfile import load_config

# No per-example deadline: CI machines are shared and a slow example is not a failure.
settings.register_profile("telehaptic", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("telehaptic")


@pytest.fixture(scope="session", autouse=True)
def _own_state_folder(tmp_path_factory):
    """Roles on loopback without --pair share the user's own pairing, kept in the user's state
    folder (telehaptic.link.pairing): the suite's, not the machine user's, for every process
    a test starts (one per worker; the roles of a test share it)."""
    os.environ["XDG_STATE_HOME"] = str(tmp_path_factory.mktemp("state"))


@pytest.fixture(scope="session")
def cfg():
    return load_config()


@pytest.fixture(autouse=True)
def _no_global_rng_use():
    """Nothing may draw from numpy's global generator (docs/design.md: one seeded generator passed in)."""
    before = np.random.get_state()[1].copy()
    yield
    assert np.array_equal(before, np.random.get_state()[1]), "a test or the code used np.random's global state"


def pytest_collection_modifyitems(config, items):
    """The longest first: the modules whose tests share sessions made once (an xdist_group:
    one worker runs them all), then the real-time sessions (tests/system), then the rest.
    Under `make test` the workers (pytest-xdist) take them as they come, and a long one
    taken last would end the run alone."""

    def order(item):
        return 0 if item.get_closest_marker("xdist_group") else 1 if item.get_closest_marker("system") else 2

    items.sort(key=order)
