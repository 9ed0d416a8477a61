"""The ILC's Q-filter cutoff (docs/findings/design.md, "Iterative learning control").

Flies the figure eight of tests/test_controller_ilc.py (amplitude 0.8 m, period 12 s,
30 s flights, true cable 0.5 m against the model's 0.62 m, PD base, noise-free) 20 times
with one `ilc` controller for each Q-filter cutoff, and prints the rms error after 15 s
of every flight (mm). Run from a checkout: ``python docs/findings/ilc_q_filter.py``.
"""

from slungload.studies import load_scenario, run_episode

FIGURE8 = {"trajectory": {"kind": "figure8", "center": [0.0, 0.0, 1.0], "amplitude_m": 0.8, "period_s": 12.0},
           "duration_s": 30.0, "plant.cable_length_m": 0.5, "model.cable_length_m": 0.62,
           "controller.kind": "ilc", "controller.trial_duration_s": 30.0}
FLIGHTS = 20


def main() -> None:
    """Print one line of per-flight errors per cutoff."""
    for cutoff_hz in (0.15, 0.2, 0.3):
        scenario = load_scenario("line", {**FIGURE8, "controller.q_filter_hz": cutoff_hz})
        controller = scenario.build_controller()
        errors = [1e3 * run_episode(scenario, controller=controller, seed=100 + j).metrics["rms_error_after_settle_m"]
                  for j in range(FLIGHTS)]
        print(f"q_filter_hz {cutoff_hz}: " + ", ".join(f"{e:.2f}" for e in errors))


if __name__ == "__main__":
    main()
