"""The MPC's new options off reproduce the commands of the MPC before they existed."""

import numpy as np
import pytest

from slungload.studies import load_scenario, run_episode

NOISE = {"quad_position_std_m": 0.002, "load_position_std_m": 0.002, "swing_angle_std_rad": 0.005}
STEP = {"kind": "step", "start": [0.0, 0.0, 1.0], "end": [0.5, 0.2, 1.2]}
# Commands recorded at commit ff1f48c (before `offset_free` and `actuator_model`) for these runs.
CASES = {
    "linear_step": {"controller.max_swing_deg": 5.0, "controller.max_accel_mps2": 3.0,
                    "controller.max_jerk_mps3": 20.0, "duration_s": 3.0, "settle_s": 2.0, "noise": NOISE,
                    "estimator": {"kind": "kalman"}, "trajectory": {**STEP, "t_step_s": 0.5}},
    "linear_figure8": {"controller.max_swing_deg": 5.0, "duration_s": 4.0, "settle_s": 2.0,
                       "trajectory": {"kind": "figure8", "amplitude_m": 1.0, "period_s": 8.0}},
    # Recorded with the converged SQP, the only nonlinear scheme then.
    "nonlinear_step": {"controller.model": "nonlinear", "controller.nlp_scheme": "sqp", "controller.max_swing_deg": 5.0,
                       "controller.max_accel_mps2": 3.0, "duration_s": 1.0, "settle_s": 0.5,
                       "trajectory": {**STEP, "t_step_s": 0.2}},
}
RECORDED = np.load(__file__.replace("test_mpc_compatibility.py", "data/mpc_commands_ff1f48c.npz"))
# The recording was made on an Intel Xeon. NumPy's and SciPy's bundled OpenBLAS choose their
# kernels by processor, so another machine can match it to round-off, not bit for bit.
# Measured on an AMD EPYC (OpenBLAS's Haswell kernels): at most 1.8e-11 m/s^2 (figure eight;
# 7.6e-13 linear step, 4.8e-13 nonlinear step), from the first command on; made to load
# OpenBLAS's Sandybridge kernels instead, the same machine gives up to 9.4e-11. A change of
# behaviour moves commands by far more: max_jerk_mps3 20.01 for 20 by 0.31 m/s^2,
# offset_free on by 4.3 m/s^2 (linear step).
COMMAND_ATOL_MPS2 = 1e-9


@pytest.mark.bitwise
@pytest.mark.parametrize("case", sorted(CASES))
def test_offset_free_off_and_no_actuator_model_reproduce_the_recorded_commands_to_round_off(case):
    scenario = load_scenario("line", {"controller.kind": "mpc", "controller.offset_free": False,
                                      "controller.actuator_model": "none", **CASES[case]})
    result = run_episode(scenario)
    commands = np.stack([result.trace[f"cmd_{a}"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(commands, RECORDED[case], rtol=0.0, atol=COMMAND_ATOL_MPS2)
