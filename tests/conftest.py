import os

from hypothesis import HealthCheck, settings

# Property tests run the full planner; wall-clock deadlines would make them flaky on a
# loaded 2-core machine, and CI needs them repeatable.
settings.register_profile("gcs", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "gcs"))
