"""One contract for every registered controller and estimator: the checks of
`slungload.testing`, which a user runs on a kind of their own.

The kinds are read from the registries when this file is collected, so a kind that a later
module registers (``register_controller`` / ``register_estimator`` on import of its
subpackage) is covered without editing this file. Only kinds that slungload itself
registers are covered, not the stand-ins other test files register for their own use.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import slungload.controllers
import slungload.estimation
from slungload.controllers import (
    CONTROLLERS,
    Controller,
    ControllerBase,
    ControllerContext,
    PDController,
    check_estimate,
    make_controller,
)
from slungload.estimation import ESTIMATORS, EstimatorContext, PassThroughEstimator, make_estimator
from slungload.plant import HUMMINGBIRD
from slungload.registry import Registry
from slungload.testing import (
    CONTROLLER_CHECKS,
    ESTIMATOR_CHECKS,
    NOISE,
    check_controller,
    check_estimator,
    check_estimator_state_is_complete,
)


def _own(registry: Registry) -> list[str]:
    return [k for k in registry.kinds() if getattr(registry.factory(k), "__module__", "").startswith("slungload.")]


CONTROLLER_KINDS = _own(CONTROLLERS)
ESTIMATOR_KINDS = _own(ESTIMATORS)


def test_the_baselines_are_covered():
    assert {"pd"} <= set(CONTROLLER_KINDS) and {"finite-difference"} <= set(ESTIMATOR_KINDS)


@pytest.mark.parametrize("check", [c for _, c in CONTROLLER_CHECKS], ids=[n for n, _ in CONTROLLER_CHECKS])
@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
def test_every_controller_kind_keeps_the_contract(kind, check):
    check(lambda: make_controller(kind, {}, ControllerContext()))


@pytest.mark.parametrize("check", [c for _, c in ESTIMATOR_CHECKS], ids=[n for n, _ in ESTIMATOR_CHECKS])
@pytest.mark.parametrize("kind", ESTIMATOR_KINDS)
def test_every_estimator_kind_keeps_the_contract(kind, check):
    check(lambda: make_estimator(kind, {}, EstimatorContext(noise=NOISE)))


def test_the_checks_accept_an_instance_as_well_as_a_factory():
    check_controller(PDController(HUMMINGBIRD, 0.02))
    check_estimator(PassThroughEstimator())


class _GravityIncluded(PDController):
    """A controller that wrongly adds g to its vertical command."""

    command_limit_mps2 = 20.0

    def act(self, t, estimate, reference):
        return super().act(t, estimate, reference) + np.array([0.0, 0.0, 9.81])


class _Unseeded(PDController):
    """A controller that draws from an unseeded generator."""

    def act(self, t, estimate, reference):
        return super().act(t, estimate, reference) + np.random.default_rng().normal(0.0, 0.01, 3)


class _AcceptsNaN(Controller):
    name = "accepts-nan"

    def reset(self, rng):
        pass

    def act(self, t, estimate, reference):
        return np.nan_to_num(estimate.load_position_m) * 0.0


class _HiddenCounter(Controller):
    """Declares no state, yet its command counts its calls."""

    name = "hidden-counter"
    state_names = ()

    def __init__(self):
        self._calls = 0

    def reset(self, rng):
        self._calls = 0

    def act(self, t, estimate, reference):
        check_estimate(estimate)
        self._calls += 1
        return np.array([0.0, 0.0, 0.01 * self._calls])


@pytest.mark.parametrize("broken, rule", [
    (lambda: _GravityIncluded(HUMMINGBIRD, 0.02), "gravity included"),
    (lambda: _Unseeded(HUMMINGBIRD, 0.02), "different numbers"),
    (lambda: _AcceptsNaN(), "must raise ValueError"),
    (lambda: _HiddenCounter(), "leaves some state out"),
])
def test_check_controller_names_the_rule_a_broken_controller_breaks(broken, rule):
    with pytest.raises(AssertionError, match=rule):
        check_controller(broken)


class _CountsUpdates(PassThroughEstimator):
    """Declares the pass-through state, yet its estimate moves with a count it keeps aside."""

    def __init__(self):
        self._updates = 0
        super().__init__()

    def update(self, observation, command):
        estimate = super().update(observation, command)
        self._updates += 1
        return dataclasses.replace(estimate, quad_position_m=estimate.quad_position_m + 1e-6 * self._updates)


def test_check_estimator_names_an_incomplete_declared_state():
    with pytest.raises(AssertionError, match="leaves some state out"):
        check_estimator_state_is_complete(_CountsUpdates)


def test_modules_register_on_import():
    # The kinds covered above are importable by name from the subpackages.
    assert slungload.controllers.make_controller is make_controller
    assert slungload.estimation.make_estimator is make_estimator


def test_the_guides_controller_of_ones_own_passes_check_controller():
    page = Path(__file__).resolve().parents[1] / "docs" / "guide" / "your-controller.md"
    (block,) = re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)
    namespace: dict = {"__name__": "guide_example"}
    # dont_inherit: the snippet runs as a reader runs it, without this module's __future__ import.
    exec(compile(block, str(page), "exec", dont_inherit=True), namespace)  # ends with check_controller(...)
    assert issubclass(namespace["HoldAbove"], ControllerBase)


class _ReturnsAList(PDController):
    """A controller whose act returns a list, not an array."""

    def act(self, t, estimate, reference):
        return super().act(t, estimate, reference).tolist()


def test_check_controller_refuses_a_command_that_is_not_a_float_array():
    with pytest.raises(AssertionError, match="float \\(3,\\) numpy array"):
        check_controller(lambda: _ReturnsAList(HUMMINGBIRD, 0.02))
