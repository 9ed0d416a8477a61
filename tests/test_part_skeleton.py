"""The part skeleton and the consistent siblings (docs/conventions.md, "The part skeleton"):
one constructor, one template `act` / `update`, one `state_names` convention, one `reset`
signature, one registration rule, one spelling of computed gains."""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np
import pytest

from slungload.controllers import (
    CONTROLLERS,
    Controller,
    ControllerBase,
    GeometricController,
    LQIController,
    LQRController,
    MPCController,
    PDController,
    PIDController,
    make_controller,
)
from slungload.controllers.registry import ControllerKind
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.estimation import ESTIMATORS, Estimator, EstimatorBase, PassThroughEstimator, make_estimator
from slungload.plant import HUMMINGBIRD
from slungload.registry import Registry
from slungload.testing import check_estimator
from slungload.trajectories import Hover

SHIPPED_CONTROLLERS = ("pd", "pid", "lqr", "lqi", "geometric", "mpc", "policy", "lspi", "ilc")


def _at_rest() -> Estimate:
    load = np.array([0.0, 0.0, 1.0])
    return Estimate(0.0, load + [0.0, 0.0, HUMMINGBIRD.cable_length_m], np.zeros(3), load, np.zeros(3), np.zeros(2),
                    np.zeros(2), np.eye(2) * 1e-6)


@pytest.mark.parametrize("kind", SHIPPED_CONTROLLERS)
def test_every_shipped_controller_is_built_on_the_skeleton(kind):
    controller = make_controller(kind)
    assert isinstance(controller, ControllerBase)
    assert controller.command_limit_mps2 == controller.options.command_limit_mps2
    assert controller.control_dt_s == 0.02 and controller.model is HUMMINGBIRD


@pytest.mark.parametrize("kind", ("pd", "lqr", "geometric"))
def test_the_skeleton_refuses_a_step_that_is_not_positive(kind):
    factory = CONTROLLERS.factory(kind)
    with pytest.raises(ValueError, match=r"^control_dt_s must be positive, got 0.0$"):
        factory.controller(HUMMINGBIRD, 0.0, factory.options())


def test_estimators_refuse_a_step_that_is_not_positive():
    for estimator in (PassThroughEstimator, *(type(make_estimator(k)) for k in ("kalman", "ukf"))):
        with pytest.raises(ValueError, match=r"^control_dt_s must be positive, got -1$"):
            estimator(HUMMINGBIRD, -1)


def test_options_without_a_command_bound_are_refused_naming_the_attribute():
    @dataclass(frozen=True)
    class NoBound:
        gain: float = 1.0

    class Mine(ControllerBase):
        name = "mine"

        def unclipped_command(self, t, estimate, reference):
            return np.zeros(3)

    with pytest.raises(TypeError, match=r"NoBound has no command_limit_mps2"):
        Mine(HUMMINGBIRD, 0.02, NoBound())


def test_the_template_bounds_the_law_and_refuses_a_non_finite_estimate():
    @dataclass(frozen=True)
    class Bound:
        command_limit_mps2: float = 2.0

    class Pushes(ControllerBase):
        name = "pushes"

        def unclipped_command(self, t, estimate, reference):
            return np.array([5.0, -5.0, 1.0])

    controller = Pushes(HUMMINGBIRD, 0.02, Bound())
    np.testing.assert_array_equal(controller.act(0.0, _at_rest(), Hover()), [2.0, -2.0, 1.0])
    bad = _at_rest()
    bad.swing_rate_radps[0] = np.nan
    with pytest.raises(ValueError, match=r"estimate.swing_rate_radps is not finite"):
        controller.act(0.0, bad, Hover())


def test_the_skeleton_needs_a_law():
    class NoLaw(ControllerBase):
        name = "no-law"

    with pytest.raises(TypeError, match="unclipped_command"):
        NoLaw(HUMMINGBIRD, 0.02, object())


def test_a_controller_of_ones_own_may_skip_the_skeleton():
    class Zero(Controller):
        name = "zero"

        def reset(self, rng):
            pass

        def act(self, t, estimate, reference):
            return np.zeros(3)

    assert Zero().act(0.0, _at_rest(), Hover()).tolist() == [0.0, 0.0, 0.0]


def test_state_names_mean_the_same_on_both_interfaces():
    assert Controller.get_state is Estimator.get_state and Controller.set_state is Estimator.set_state
    assert Controller.state_names is Estimator.state_names

    class Stateless(Estimator):
        name = "stateless"
        state_names = ()

        def reset(self, rng):
            pass

        def update(self, observation, command):
            raise AssertionError("not called")

    estimator = Stateless()
    assert estimator.get_state().shape == (0,)
    estimator.set_state(np.zeros(0))
    with pytest.raises(ValueError, match=r"^estimator 'stateless' has no state, got 2 numbers$"):
        estimator.set_state(np.zeros(2))

    class Undeclared(Stateless):
        name = "undeclared"
        state_names = None

    with pytest.raises(NotImplementedError, match=r"^estimator 'undeclared' \(Undeclared\) does not declare"):
        Undeclared().get_state()

    class Default(Controller):
        name = "default"

        def reset(self, rng):
            pass

        def act(self, t, estimate, reference):
            return np.zeros(3)

    assert Default().state_names is None
    with pytest.raises(NotImplementedError, match=r"^controller 'default' \(Default\) does not declare"):
        Default().set_state(np.zeros(0))


def test_reset_takes_a_generator_on_both_interfaces():
    for method in (Controller.reset, Estimator.reset, ControllerBase.reset, PassThroughEstimator.reset,
                   type(make_estimator("kalman")).reset):
        assert list(inspect.signature(method).parameters) == ["self", "rng"], method


def test_every_shipped_estimator_is_built_on_the_skeleton():
    for kind in ESTIMATORS.kinds():
        estimator = make_estimator(kind)
        assert isinstance(estimator, EstimatorBase) and estimator.control_dt_s == 0.02


def test_registering_a_kind_twice_is_an_error_unless_it_says_replace():
    registry: Registry = Registry("controller", dict)
    registry.register("a", lambda options, context: 1)
    with pytest.raises(ValueError, match=r"^controller kind 'a' is registered already \(pass replace=True"):
        registry.register("a", lambda options, context: 2)
    registry.register("a", lambda options, context: 2, replace=True)
    assert registry.make("a") == 2


def test_a_kind_registered_for_a_with_block_is_gone_after_it_and_a_replaced_one_is_back():
    registry: Registry = Registry("estimator", dict)
    registry.register("kept", lambda options, context: "original", aliases=("k",))
    with registry.registered("extra", lambda options, context: "extra", aliases=("e",)):
        assert registry.kinds() == ("extra", "kept") and registry.make("e") == "extra"
    assert registry.kinds() == ("kept",) and registry.aliases() == {"k": "kept"}
    with pytest.raises(RuntimeError, match="inside"), \
            registry.registered("kept", lambda options, context: "stand-in", replace=True):
        assert registry.make("k") == registry.make("kept") == "stand-in"
        raise RuntimeError("inside")
    assert registry.make("kept") == "original" and registry.aliases() == {"k": "kept"}
    with pytest.raises(ValueError, match="'kept' is registered already"), \
            registry.registered("kept", lambda options, context: "other"):
        pass
    assert registry.make("kept") == "original"


def test_a_shipped_kind_cannot_be_replaced_by_accident():
    with pytest.raises(ValueError, match="'pd' is registered already"):
        CONTROLLERS.register("pd", ControllerKind(PDController, type(PDController(HUMMINGBIRD, 0.02).options)))


def test_an_alias_builds_the_same_part_and_is_not_a_kind_of_its_own():
    registry: Registry = Registry("estimator", dict)
    registry.register("long-name", lambda options, context: "part", aliases=("short",))
    assert registry.kinds() == ("long-name",) and registry.aliases() == {"short": "long-name"}
    assert registry.make("short") == "part" and registry.canonical("short") == "long-name"
    with pytest.raises(ValueError, match="'short' is registered already"):
        registry.register("short", lambda options, context: "other")
    with pytest.raises(ConfigError, match=r"^\[estimator\] unknown kind 'x' \(known: long-name; aliases: short\)$"):
        registry.make("x")


def test_none_is_the_documented_alias_of_the_finite_difference_estimator():
    assert "none" not in ESTIMATORS.kinds() and ESTIMATORS.canonical("none") == "finite-difference"
    assert type(make_estimator("none")) is type(make_estimator("finite-difference")) is PassThroughEstimator
    assert make_estimator("none").name == "finite-difference"


def test_computed_gains_have_one_public_spelling():
    pd = PDController(HUMMINGBIRD, 0.02)
    np.testing.assert_array_equal(pd.gains["kp"], [4.0, 4.0, 9.0])
    np.testing.assert_array_equal(pd.gains["kd"], [3.6, 3.6, 6.0])
    pid = PIDController(HUMMINGBIRD, 0.02)
    assert set(pid.gains) == {"kp", "kd", "ki"}
    np.testing.assert_array_equal(pid.gains["ki"], [0.2, 0.2, 3.0])
    lqr = LQRController(HUMMINGBIRD, 0.02)
    np.testing.assert_array_equal(lqr.gains["k_xy"], lqr.horizontal.K[0])
    np.testing.assert_array_equal(lqr.gains["k_z"], lqr.vertical.K[0])
    lqi = LQIController(HUMMINGBIRD, 0.02)
    assert set(lqi.gains) == {"k_xy", "k_z", "k_int"} and lqi.gains["k_int"].shape == (3,)
    mpc = MPCController(HUMMINGBIRD, 0.02)
    np.testing.assert_array_equal(mpc.gains["k_xy"], mpc.lqr.gains["k_xy"])
    geometric = GeometricController(HUMMINGBIRD, 0.02)
    assert geometric.gains["k_x"] == pytest.approx(HUMMINGBIRD.total_mass_kg * 4.0)


def test_gains_are_copies():
    lqr = LQRController(HUMMINGBIRD, 0.02)
    lqr.gains["k_xy"][:] = 0.0
    assert np.all(lqr.gains["k_xy"] != 0.0)


class _LastReading(EstimatorBase):
    """An estimator of one's own on the skeleton: the pass-through estimator's estimates."""

    name = "last-reading"

    def __init__(self, model=HUMMINGBIRD, control_dt_s=0.02, noise=None, options=None):
        super().__init__(model, control_dt_s, noise, options)
        self._inner = PassThroughEstimator(model, control_dt_s)

    def reset(self, rng):
        self._inner.reset(rng)

    def update_checked(self, observation, command):
        return self._inner.update_checked(observation, command)


def test_an_estimator_of_ones_own_on_the_skeleton_passes_check_estimator():
    check_estimator(_LastReading)


def test_the_estimator_template_checks_the_inputs_before_the_kinds_update():
    estimator = _LastReading()
    with pytest.raises(ValueError, match=r"^command must be finite"):
        estimator.update(None, np.array([np.nan, 0.0, 0.0]))
