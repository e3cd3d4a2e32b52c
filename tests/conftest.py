"""Test-wide settings: hypothesis draws the same examples on every run, so a run of the suite is
deterministic (a failure reproduces; CI cannot fail on an example no earlier run drew).
``pytest --hypothesis-profile=explore`` draws fresh random examples instead, to look further."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile("deterministic")
