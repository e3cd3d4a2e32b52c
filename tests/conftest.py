"""Test-wide settings: hypothesis draws the same examples on every run, so a run of the suite is
deterministic (a failure reproduces; CI cannot fail on an example no earlier run drew), and no
example has a deadline (speed is measured by benchmarks/, not by tests: on a loaded 2-core machine
an example's first call into a compiled kernel can pass hypothesis's default 200 ms).
``pytest --hypothesis-profile=explore`` draws fresh random examples instead, to look further."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, database=None, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile("deterministic")
