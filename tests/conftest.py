"""Shared test configuration: hypothesis profiles and the Agg backend."""

import os

import matplotlib

matplotlib.use("Agg")

from hypothesis import HealthCheck, settings

settings.register_profile("dev", max_examples=10, deadline=None)
# ci draws the same examples on every run (derandomize): a submission's CI
# verdict must not depend on luck; dev and thorough explore afresh each time.
settings.register_profile(
    "ci", max_examples=40, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile(
    "thorough", max_examples=500, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# PROTO_REF_TEST_BACKEND=<backend> runs the whole suite with that VM backend
# as the default (every engine-equality property then checks it against the
# reference); unset, the default is the package's (auto).
_backend = os.environ.get("PROTO_REF_TEST_BACKEND")
if _backend:
    from proto_ref.vm import backends as _backends

    _backends.set_default(_backend)
