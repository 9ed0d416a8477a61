"""
A small study and its report
============================

A study flies every controller on every condition of its sweep, on the same seeds, and
its report compares them. This one is a small slice of the catalog study ``headline``
(``slungload study headline``, which sweeps trajectories and load masses too): PD, PID,
LQR and the online LSPI tracker (with its learning-off companion ``lspi.off``, added by
the study) when the true cable is 0.4 to 0.9 m and every controller is told the nominal
0.62 m; 3 seeds, 20 s flights. A study file holds the same tables in TOML
(docs/conventions.md, "Study files (TOML)").
"""

# %%
# Run it
# ------
# `study_from_dict` checks every condition before any run starts; `run_study` records
# each run in the folder as it finishes (running it again resumes); `build_report` writes
# ``report.md`` and its figures.

import tempfile
from pathlib import Path

from slungload.studies.executor import run_study
from slungload.studies.report import build_report
from slungload.studies.study import study_from_dict
from slungload.studies.study_results import load_results
from slungload.studies.summary_figure import summary_figure

study = study_from_dict({
    "name": "cable-length-small",
    "seed": 7,
    "controllers": ["pd", "pid", "lqr", "lspi"],
    "seeds": 3,
    "base": {
        "duration_s": 20.0,
        "settle_s": 8.0,
        "trajectory": {"kind": "line", "start": [-1.0, -1.0, 1.0], "end": [1.0, 1.0, 1.0], "period_s": 20.0},
        "noise": {"quad_position_std_m": 0.002, "load_position_std_m": 0.002, "swing_angle_std_rad": 0.005},
    },
    "sweep": [{"key": "plant.cable_length_m", "values": [0.4, 0.62, 0.9]}],
})
out = Path(tempfile.mkdtemp()) / "cable-length-small"
status = run_study(study, out)
report = build_report(out)
print(f"{status.ran} runs in {status.wall_s:.1f} s; the report: {report.name}, figures: "
      + ", ".join(sorted(p.name for p in (out / "figures").glob("*.png"))))

# %%
# The answer first
# ----------------
# The report opens with its summary figure: each cell the paired ratio of a controller's
# rms error after settling to that condition's best baseline (log colour scale; ▼ / ▲ a
# 95% interval wholly below / above 1, ● the best baseline itself).

results = load_results(out)
summary = summary_figure(results)

# %%
# Then the table of verdicts, and the full matrices after it (printed here up to the
# first of them).

text = report.read_text()
print("\n## ".join(text.split("\n## ")[:3]))

# %%
# Every figure of the report keeps the figure rules (docs/conventions.md, "Figures"): here
# the metrics against the swept cable length, with no panel for a metric that is constant
# over the study nor for a counter, and colour families for baselines and learners.

metrics_figure = next((out / "figures").glob("metrics_vs_*.png"))
