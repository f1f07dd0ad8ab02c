"""Shared test set-up: ROS 2 traffic of a test run stays on this machine and in its own domain."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope='session', autouse=True)
def isolated_ros_domain():
    """Give this run a ROS domain of its own (1..101, from the pid) on localhost only.

    Child processes (nodes under test) inherit the environment.

    Yields:
        The domain id.
    """
    saved = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    domain = 1 + os.getpid() % 101
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    yield domain
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
