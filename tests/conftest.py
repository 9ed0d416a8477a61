"""Test-session settings: hypothesis runs the same examples on every machine and run."""

from __future__ import annotations

import os

from hypothesis import settings

# derandomize: the examples come from a fixed seed (each test's, by its name), so CI sees the
# cases a developer saw; database=None: no example saved by an earlier run changes them.
settings.register_profile("slungload", derandomize=True, database=None, deadline=None)
# A search beyond those cases (new examples on every run, none saved):
# SLUNGLOAD_HYPOTHESIS_PROFILE=explore pytest tests/test_fuzz.py
settings.register_profile("explore", derandomize=False, database=None, deadline=None)
settings.load_profile(os.environ.get("SLUNGLOAD_HYPOTHESIS_PROFILE", "slungload"))
