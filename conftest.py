"""Every test gets its own ROS_DOMAIN_ID and keeps DDS discovery on this machine."""
import os
import random

import pytest

_BASE = random.Random(os.getpid()).randrange(1, 80)
_count = 0


@pytest.fixture(autouse=True)
def ros_domain(monkeypatch):
    global _count
    _count += 1
    domain = 1 + (_BASE + _count) % 100        # 1..100: valid for Fast DDS port mapping on Linux
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain
