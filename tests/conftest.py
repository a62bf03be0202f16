import os

from hypothesis import HealthCheck, settings

# Property tests run the full planner; wall-clock deadlines would make them flaky on a
# loaded 2-core machine, and CI needs them repeatable.
settings.register_profile("gcs", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "gcs"))

# TestClient sends `Host: testserver`; the service answers only the Host names it is
# configured for (api.hosts), so the in-process tests name it. Explicit Settings(...) and
# `gcs serve` (which sets this from its flags) override it.
os.environ.setdefault("GCS_ALLOWED_HOSTS", '["testserver", "localhost", "127.0.0.1", "::1"]')
