"""Test-wide configuration: Hypothesis runs reproducibly in CI.

With the environment variable ``CI`` set (CI sets ``CI=true``), every property test draws
the same examples on every run (derandomized, no example database carried between runs),
has no deadline (a loaded 2-core runner must not turn slowness into a failure) and prints
the blob to reproduce a failure with ``@reproduce_failure``. Locally the default profile
stays: random examples and the local database, which is how new counter-examples are found.
Tests may narrow ``max_examples`` or repeat ``deadline=None``/``derandomize=True`` in their
own ``@settings``; none may set ``derandomize=False`` or a database.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    print_blob=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
if os.environ.get("CI"):
    settings.load_profile("ci")
