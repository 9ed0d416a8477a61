"""The "lspi-z" tracker of the headline study learns to remove part of the height offset
that a cable-length error leaves (the PD base lifts the vehicle by the nominal cable)."""

import numpy as np
import pytest

from slungload.controllers import ControllerContext, LSPITracker, LSPITrackerOptions, make_controller
from slungload.errors import ConfigError
from slungload.metrics import axis_errors
from slungload.plant import HUMMINGBIRD
from slungload.studies import run_episode
from slungload.studies.scenario import scenario_from_dict
from slungload.studies.study import load_study


def _headline(controller: dict, cable_length_m: float):
    study = load_study("headline")
    data = dict(study.base)
    data["controller"] = controller
    return scenario_from_dict(data, {"plant.cable_length_m": cable_length_m})


def _lspi_z_options() -> dict:
    spec = next(s for s in load_study("headline").controllers if s.label == "lspi-z")
    return {"kind": spec.kind, **spec.options}


def _z_error_after_settle_m(scenario, seed: int) -> float:
    result = run_episode(scenario, seed=seed)
    assert not result.metrics["diverged"]
    return axis_errors(result.trace, scenario.settle_s)[1]


def test_z_options_set_only_the_z_agents_scales_and_default_to_the_shared_ones():
    tracker = LSPITracker(HUMMINGBIRD, 0.05, LSPITrackerOptions(error_scale_z_m=0.4, max_correction_z_mps2=2.5))
    assert tracker.agent.basis.state_hi[:, 0].tolist() == [0.02, 0.02, 0.4]
    assert tracker.agent.basis.action_hi.tolist() == [0.05, 0.05, 2.5]
    assert LSPITracker(HUMMINGBIRD, 0.05).agent.basis.state_hi[:, 0].tolist() == [0.02, 0.02, 0.02]


@pytest.mark.parametrize("options", [{"error_scale_z_m": "wide"}, {"error_scale_z_m": 0.0},
                                     {"action_weight_z": -1e-4}])
def test_bad_z_options_are_one_line_config_errors(options):
    with pytest.raises(ConfigError, match=next(iter(options))):
        make_controller("lspi", options, ControllerContext(model=HUMMINGBIRD, control_dt_s=0.02))


def test_lspi_z_learns_online_to_shrink_the_height_offset_of_a_short_cable():
    # Measured (seeds 0-3, 40 s, cable 0.4 m, told 0.62 m): PD 220 mm in z after settle
    # on every seed; lspi-z 193, 55, 27, 57 mm (mean 83). Seeds differ a lot: some do
    # not learn the offset within the episode, hence a bound on the mean.
    seeds = range(4)
    pd = [_z_error_after_settle_m(_headline({"kind": "pd"}, 0.4), s) for s in seeds]
    learned = [_z_error_after_settle_m(_headline(_lspi_z_options(), 0.4), s) for s in seeds]
    assert np.mean(learned) <= 0.6 * np.mean(pd)
    assert max(learned) < min(pd)
