"""Test-session settings: hypothesis runs the same examples on every machine and run, and
every test finds the part registries holding the kinds slungload ships, and leaves them so."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from slungload.controllers import CONTROLLERS
from slungload.estimation import ESTIMATORS
from slungload.trajectories import TRAJECTORIES

# derandomize: the examples come from a fixed seed (each test's, by its name), so CI sees the
# cases a developer saw; database=None: no example saved by an earlier run changes them.
settings.register_profile("slungload", derandomize=True, database=None, deadline=None)
# A search beyond those cases (new examples on every run, none saved):
# SLUNGLOAD_HYPOTHESIS_PROFILE=explore pytest tests/test_fuzz.py
settings.register_profile("explore", derandomize=False, database=None, deadline=None)
settings.load_profile(os.environ.get("SLUNGLOAD_HYPOTHESIS_PROFILE", "slungload"))


def _registered() -> dict[str, tuple]:
    return {registry.table: (registry.kinds(), registry.aliases())
            for registry in (CONTROLLERS, ESTIMATORS, TRAJECTORIES)}


# Taken before pytest imports any test module: importing slungload registers every shipped kind.
SHIPPED = _registered()


def _leaked() -> str:
    """What the registries hold beyond (or short of) the shipped kinds and aliases; "" if nothing."""
    now, found = _registered(), []
    for table, (kinds, aliases) in SHIPPED.items():
        extra, missing = sorted(set(now[table][0]) - set(kinds)), sorted(set(kinds) - set(now[table][0]))
        if extra or missing or now[table][1] != aliases:
            found.append(f"[{table}] extra kinds {extra}, missing {missing}, "
                         f"aliases {now[table][1]} (shipped {aliases})")
    return "; ".join(found)


@pytest.fixture(autouse=True)
def _registries_hold_the_shipped_kinds():
    """A kind registered at a test module's import or left by a test is there for every later
    test of the process, which depends on what ran before it (the scenario fuzz test draws
    from the registered kinds; it flew a test's controller that ends its process). A test
    registers its kinds with `slungload.registry.Registry.registered` for its own duration."""
    assert not _leaked(), f"before this test the registries differ from the shipped ones: {_leaked()}"
    yield
    assert not _leaked(), f"this test left the registries differing from the shipped ones: {_leaked()}"
