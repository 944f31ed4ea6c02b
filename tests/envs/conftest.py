"""Fixtures for the task tests."""

from __future__ import annotations

import pytest
from env_helpers import ENV_CLASSES


@pytest.fixture(params=sorted(ENV_CLASSES))
def env_type(request) -> str:
    return request.param


@pytest.fixture
def make_env():
    """Build task envs by type; closes them (and their GL contexts) after the test."""
    envs = []

    def make(env_type: str, **kwargs):
        env = ENV_CLASSES[env_type](**kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()
