"""Which base the LSPI correction has to improve (docs/findings/lspi.md, "Which base").

Flies `slungload reproduce`'s line protocol (paper_line, 20 Hz, seeds 0-2, noise-free;
`slungload.studies.reproduce.learning_comparison`, as tests/test_lspi_claims.py does) for
the paper_line tracker as shipped and three variants, online in one flight from scratch
and frozen after `LEARNING_EPISODES` learning episodes, each against its base with
learning off, and prints the means and the relative improvement of the mean (positive:
the learner better). Run from a checkout: ``python docs/findings/lspi_bases.py``.
"""

from slungload.studies.reproduce import FEEDFORWARD_BASE, LEARNING_EPISODES, PAPER_SEEDS, learning_comparison

# paper_line.toml's [controller] table, and the tuning study's one-change variants.
SHIPPED = {"base": {"kind": "pd", "feedforward": False}, "use_rates": True, "rate_order": 1,
           "error_scale_m": 0.05, "max_correction_mps2": 0.1, "max_correction_z_mps2": 0.1}
VARIANTS = {
    "shipped (base without feedforward)": SHIPPED,
    "no rates": {**SHIPPED, "use_rates": False},
    "slower exploration decay (eps_decay 0.00375)": {**SHIPPED, "eps_decay": 0.00375},
    "default tracker (base with feedforward)": FEEDFORWARD_BASE,
}


def main() -> None:
    """Print one line per variant and protocol."""
    print(f"paper_line, seeds {list(PAPER_SEEDS)}, noise-free; rms error after 15 s (mm), rms swing (deg)")
    for name, options in VARIANTS.items():
        for protocol, episodes in (("online", 0), (f"frozen after {LEARNING_EPISODES}", LEARNING_EPISODES)):
            c = learning_comparison(PAPER_SEEDS, options=options, learn_episodes=episodes)
            e, s = c["rms_error_after_settle_m"], c["rms_swing_deg"]
            print(f"{name}, {protocol}: learner {1e3 * e['lspi_mean']:.1f} vs base {1e3 * e['pd_mean']:.1f} mm"
                  f" (improvement {100 * e['improvement']:+.0f} %), swing {s['lspi_mean']:.2f} vs"
                  f" {s['pd_mean']:.2f} deg ({100 * s['improvement']:+.0f} %)")


if __name__ == "__main__":
    main()
