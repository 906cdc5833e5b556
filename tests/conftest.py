"""Test-wide settings.

Hypothesis: no per-example deadline (timings belong in benchmarks, and a loaded 2-core CI machine would
make a deadline flaky); under CI (``CI=true``) the examples are derandomized, so a red run is reproducible.
"""

import os

from hypothesis import settings

settings.register_profile("deixis", deadline=None)
settings.register_profile("deixis-ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("deixis-ci" if os.environ.get("CI") == "true" else "deixis")
