"""Fixtures shared by the test packages.

The Baxter left arm's plant, its Newton-Euler regressor and its base parameters are
built once per session (``baxter_model``); the tests of each package take the parts
they need from it and never modify it. This folder is on sys.path (pytest's default
import mode), so helper modules here (arm_plants) import from any test folder.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

#: The project's top folder (README.md, diagrams/, benchmarks/, models/).
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def baxter_model():
    """Baxter's left arm: ``plant`` (finalized MultibodyPlant), ``regressor``
    (InertialRegressor), ``base`` (BaseParameters), ``phi`` (the plant's standard
    parameters, 10 N) and ``phi_r`` (their base projection)."""
    from drakeft.dynamics import BaseParameters, InertialRegressor
    from drakeft.models import make_baxter_plant

    plant = make_baxter_plant()
    regressor = InertialRegressor(plant)
    base = BaseParameters.from_regressor(regressor)
    phi = regressor.parameters(plant.CreateDefaultContext())
    return SimpleNamespace(
        plant=plant, regressor=regressor, base=base, phi=phi, phi_r=base.project(phi)
    )
