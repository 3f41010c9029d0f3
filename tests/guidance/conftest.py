"""Fixtures of the guidance unit tests."""
from __future__ import annotations

import pytest

from fmus.guidance.flight_model import OnboardModel
from support.guidance import onboard_model


@pytest.fixture(scope="module")
def model() -> OnboardModel:
    """The on-board model of the default vehicle, exactly as Guidance.fmu builds it."""
    return onboard_model()
