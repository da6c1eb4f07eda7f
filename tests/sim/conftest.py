"""A virtual lab per test, on real ptys."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime

import pytest

from gausslab.sim.lab import VirtualLab
from gausslab.sim.world import World

EPOCH_SIM = datetime(2026, 3, 1, 1, 0, tzinfo=UTC)


@pytest.fixture
def quiet_lab() -> Iterator[VirtualLab]:
    """No drift or diurnal variation, so readings compare tightly with the model."""
    world = World(seed=4, drift_nt_per_sqrt_s=0.0, diurnal_amplitude_nt=0.0)
    with VirtualLab(world=world, acceleration=200, epoch_sim=EPOCH_SIM) as lab:
        yield lab


@pytest.fixture
def station(quiet_lab):
    with quiet_lab.open_station() as station:
        yield station
