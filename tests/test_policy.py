"""Controller kind "policy": a Python callable on the observation vector, in a study beside
the shipped controllers, with one-line errors for bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from slungload.cli import main
from slungload.controllers import ControllerContext, PDOptions, PolicyController, PolicyOptions, make_controller
from slungload.controllers.policy import OBSERVATION_NAMES, observation_vector, probe_observation
from slungload.errors import ConfigError
from slungload.estimate import Estimate
from slungload.plant import HUMMINGBIRD
from slungload.reference import ReferenceSample
from slungload.studies import load_scenario, run_episode
from slungload.studies.executor import run_study
from slungload.studies.report import build_report
from slungload.studies.results_store import read_rows
from slungload.studies.study import load_study
from slungload.testing import check_controller
from slungload.trajectories import Hover

POLICIES = Path(__file__).resolve().parent / "data" / "policies.py"


def _policy(name: str, **options) -> PolicyController:
    return make_controller("policy", {"function": f"{POLICIES}:{name}", **options}, ControllerContext())


@pytest.mark.parametrize("name, options", [
    ("pd_act", {"normalize_action": False}),
    ("nudge", {"base": "pd"}),
    ("nudge", {"base": {"kind": "lqr"}, "residual_limit_mps2": 0.5}),
])
def test_a_policy_controller_keeps_the_controller_contract(name, options):
    check_controller(lambda: _policy(name, **options))


def test_the_observation_holds_the_estimate_and_the_reference_in_the_documented_order():
    obs = probe_observation(HUMMINGBIRD)
    assert obs.shape == (len(OBSERVATION_NAMES),) == (25,)
    named = dict(zip(OBSERVATION_NAMES, obs, strict=True))
    assert named["quad_z_m"] == pytest.approx(1.62) and named["load_z_m"] == 1.0 and named["ref_z_m"] == 1.0


def test_observations_beyond_their_bounds_are_clipped():
    far = Estimate(0.0, np.array([5e3, 0, 0]), np.zeros(3), np.zeros(3), np.zeros(3), np.array([4.0, 0.0]),
                   np.zeros(2), np.eye(2))
    obs = observation_vector(far, ReferenceSample(np.zeros(3), np.zeros(3), np.zeros(3)))
    assert obs[0] == 1000.0 and obs[12] == pytest.approx(np.pi)


def test_a_policy_that_reimplements_pd_flies_the_pd_episode_exactly():
    scenario = load_scenario("noise", {"duration_s": 3.0, "settle_s": 1.0})
    pd = run_episode(scenario, seed=4)
    policy = run_episode(scenario, seed=4, controller=_policy("pd_act", normalize_action=False))
    assert all(np.array_equal(pd.trace[k], policy.trace[k]) for k in pd.trace)


def _hover_estimate() -> Estimate:
    obs = probe_observation(HUMMINGBIRD)
    return Estimate(0.0, obs[0:3], obs[3:6], obs[6:9], obs[9:12], obs[12:14], obs[14:16], np.full((2, 2), np.nan))


def test_a_residual_is_scaled_by_its_bound_and_added_to_the_base():
    controller = PolicyController(HUMMINGBIRD, 0.02, PolicyOptions(base=PDOptions(), residual_limit_mps2=0.5),
                                  policy=lambda obs: np.array([1.0, -0.5, 3.0]))
    reference = Hover(position=(0.0, 0.0, 1.2))
    controller.reset(np.random.default_rng(0))
    base = make_controller("pd", {}, ControllerContext(model=HUMMINGBIRD)).act(0.0, _hover_estimate(), reference)
    command = controller.act(0.0, _hover_estimate(), reference)
    np.testing.assert_array_equal(controller.action_mps2, [0.5, -0.25, 0.5])  # 3.0 clipped to 1 first
    np.testing.assert_array_equal(command, base + [0.5, -0.25, 0.5])


def test_without_a_base_the_action_is_the_command_within_max_accel():
    controller = PolicyController(HUMMINGBIRD, 0.02, PolicyOptions(max_accel_mps2=10.0),
                                  policy=lambda obs: np.array([0.5, -2.0, 0.0]))
    command = controller.act(0.0, _hover_estimate(), Hover(position=(0.0, 0.0, 1.0)))
    np.testing.assert_array_equal(command, [5.0, -10.0, 0.0])
    assert controller.command_limit_mps2 == 10.0


STUDY = """
name = "external"
seed = 3
controllers = [
    "pd", "lqr",
    {kind = "policy", label = "pd-policy", function = "policies.py:pd_act", normalize_action = false},
    {kind = "policy", label = "nudged", function = "policies.py:nudge", base = "pd", residual_limit_mps2 = 0.05},
]
seeds = 2

[base]
duration_s = 2.0
settle_s = 1.0
[base.trajectory]
kind = "line"
start = [-1.0, -1.0, 1.0]
end = [1.0, 1.0, 1.0]
period_s = 20.0
[base.noise]
quad_position_std_m = 0.005
swing_angle_std_rad = 0.005

[[sweep]]
key = "plant.cable_length_m"
values = [0.5, 0.62]
"""


def test_a_study_with_policy_controllers_runs_and_reports_beside_pd_and_lqr(tmp_path):
    # The policy file sits beside the study file and is named relative to it.
    (tmp_path / "study").mkdir()
    shutil.copy(POLICIES, tmp_path / "study" / "policies.py")
    (tmp_path / "study" / "external.toml").write_text(STUDY)
    study = load_study(tmp_path / "study" / "external.toml")
    out = tmp_path / "out"
    status = run_study(study, out, progress=False)
    assert status.ran == 16 and status.failed == 0
    report = build_report(out, figures=False).read_text()
    assert "pd-policy" in report and "nudged" in report
    rows = read_rows(out / "runs.csv")
    by = {(r["controller"], r["plant.cable_length_m"], r["seed"]): r for r in rows}
    metrics = ("rms_error_after_settle_m", "rms_swing_deg", "max_error_m", "control_effort")
    for (controller, cable, seed), row in by.items():
        assert row["status"] == "ok"
        if controller == "pd-policy":  # the same seeds and noise as pd, so the same numbers
            assert [row[m] for m in metrics] == [by["pd", cable, seed][m] for m in metrics]


def _run(tmp_path, capsys, **controller):
    scenario = tmp_path / "s.toml"
    table = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in controller.items())
    scenario.write_text(f'duration_s = 0.2\n[trajectory]\nkind = "hover"\n[controller]\nkind = "policy"\n{table}\n')
    code = main(["run", str(scenario), "--out", str(tmp_path / "out")])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("function, message", [
    ("no/such/file.py:act", "[controller] function: no file 'no/such/file.py'"),
    ("no_such_module_xyz:act",
     "[controller] function: no module named 'no_such_module_xyz' (for 'no_such_module_xyz:act')"),
    (f"{POLICIES}:missing", f"[controller] function: '{POLICIES}' has no attribute 'missing'"),
    (f"{POLICIES}:KP", f"[controller] function: '{POLICIES}:KP' is not callable"),
    ("act", "[controller] function must be 'module:function' or 'path/to/file.py:function', got 'act'"),
    (f"{POLICIES}:two_numbers",
     f"[controller] policy '{POLICIES}:two_numbers' returned shape (2,), expected (3,) (on a hover observation)"),
    (f"{POLICIES}:not_finite",
     f"[controller] policy '{POLICIES}:not_finite' returned a non-finite action [0.0, nan, 0.0] "
     "(on a hover observation)"),
    (f"{POLICIES}:raises",
     f"[controller] policy '{POLICIES}:raises' failed on a hover observation: KeyError: 'weights'"),
])
def test_a_bad_policy_is_a_one_line_error_at_the_command_line(function, message, tmp_path, capsys):
    code, err = _run(tmp_path, capsys, function=function)
    assert code == 2 and err == f"slungload: error: {message}\n"


def test_a_policy_that_goes_non_finite_in_flight_is_a_one_line_error(tmp_path, capsys):
    code, err = _run(tmp_path, capsys, function=f"{POLICIES}:late_nan")
    assert code == 2 and err.startswith(f"slungload: error: policy '{POLICIES}:late_nan' returned a non-finite action")
    assert err.count("\n") == 1


def test_a_bad_base_is_a_one_line_error():
    with pytest.raises(ConfigError,
                       match=r"^\[controller\] base must be 'none' or another controller kind than 'policy'$"):
        make_controller("policy", {"base": "policy"})
    with pytest.raises(ConfigError, match=r"^\[controller.base\] kp_xy must be positive, got -1.0$"):
        make_controller("policy", {"base": {"kind": "pd", "kp_xy": -1.0}})
