"""Fixtures shared by the test modules (session-scoped: one derivation or URDF load per run).

``models.Dynamics`` and ``models.Robot`` are immutable, so one object serves every test; a
test that patches an attribute does it with ``monkeypatch``, which restores it afterwards.
Helpers that build the real robots live in :mod:`tests.robots`.
"""

from __future__ import annotations

import functools

import pytest

import models
from tests import robots


@pytest.fixture(scope="session")
def dyn_2r():
    """The planar 2R arm, derived."""
    return models.derive(models.planar_2r())


@pytest.fixture(scope="session")
def dyn_2r_payload():
    """The planar 2R arm with a ``payload_mass`` parameter, default 0 kg."""
    return models.derive(models.planar_2r(), parameters={"payload_mass": 0.0})


@pytest.fixture(scope="session")
def dyn_2r_payload_05():
    """The planar 2R arm with a ``payload_mass`` parameter, default 0.5 kg."""
    return models.derive(models.planar_2r(), parameters={"payload_mass": 0.5})


@pytest.fixture(scope="session")
def panda():
    """The Franka Panda (fingers locked at 0, tool frame ``panda_hand_tcp``), with friction."""
    return robots.panda()[0]


@pytest.fixture(scope="session")
def ur5():
    """The UR5 (tool frame ``tool0``), with friction."""
    return robots.ur5()[0]


@pytest.fixture
def no_work(monkeypatch):
    """No test runs an experiment unless it says so: validation must stop first (the
    ocp.experiments test modules use it for every test, by ``pytestmark``)."""
    import ocp.experiments.runner

    def refuse(*a, **k):
        raise AssertionError("an experiment was run: the spec should have been refused")

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", refuse)
    monkeypatch.setattr(ocp.experiments.runner, "run_single", refuse)


@pytest.fixture
def refused(tmp_path, capsys, no_work):
    """:func:`tests.experiments_helpers.refused` with this test's ``tmp_path`` and ``capsys``:
    ``refused(text, *words, args=())``."""
    from tests import experiments_helpers

    return functools.partial(experiments_helpers.refused, tmp_path, capsys)


@pytest.fixture
def cli_refused(capsys, no_work):
    """:func:`tests.experiments_helpers.cli_refused` with this test's ``capsys``:
    ``cli_refused(argv, *words)``."""
    from tests import experiments_helpers

    return functools.partial(experiments_helpers.cli_refused, capsys)
