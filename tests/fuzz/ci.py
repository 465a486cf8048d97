"""The hypothesis settings the CI fuzz tests share: bounded (their examples), no deadline (a
case's time is the oracle's to judge), no example database; derandomized by the "ci" profile
(tests/conftest.py)."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

FUZZ = settings(
    max_examples=250,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
