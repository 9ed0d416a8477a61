"""The held-out cells the adaptive geometric row's cable loop was chosen on.

Flies the headline study's base (``slungload/studies/catalog/headline.toml``) on its line
and figure eight with true cables of 0.45 and 0.8 m (the headline judges 0.4, 0.5, 0.62,
0.75 and 0.9 m) and seeds 100-102 (the headline's seeds come from ``seed = 2013``), for
the geometric controller told the nominal 0.62 m and for the adaptive one at several
cable-loop gains, both on the ``ekf`` with ``ki_load_z = 1`` as in the headline. Prints
the mean over the seeds of the rms load error after settle and its horizontal and
vertical parts, in mm. Run from the repository root::

    python docs/findings/heldout_geometric_cable_loop.py          # about 2 min on 2 cores

The numbers are in docs/findings/headline.md, "Tuning".
"""

from __future__ import annotations

import copy
import tomllib
from concurrent.futures import ProcessPoolExecutor
from importlib import resources

import numpy as np

from slungload.studies import run_episode, scenario_from_dict

HEADLINE = tomllib.loads((resources.files("slungload.studies") / "catalog" / "headline.toml").read_text())
TRAJECTORIES = dict(zip(("line", "figure eight"), HEADLINE["sweep"][0]["values"], strict=True))
CABLES_M = (0.45, 0.8)
SEEDS = (100, 101, 102)
#: (row, kp_cable, kd_cable): the non-adaptive row at the defaults, the adaptive row at candidates.
CANDIDATES = (("told 0.62 m", 64.0, 16.0), ("adaptive", 64.0, 16.0), ("adaptive", 64.0, 13.5),
              ("adaptive", 72.0, 15.0), ("adaptive", 72.0, 16.0), ("adaptive", 76.0, 16.0),
              ("adaptive", 81.0, 18.0), ("adaptive", 100.0, 20.0))


def errors_mm(cell: tuple[str, float, str, float, float, int]) -> tuple[float, float, float]:
    """(rms, rms xy, rms z) after settle of one flight, mm (inf when it diverged)."""
    trajectory, cable_m, row, kp_cable, kd_cable, seed = cell
    data = copy.deepcopy(HEADLINE["base"])
    data["trajectory"] = copy.deepcopy(TRAJECTORIES[trajectory])
    data["plant"] = dict(data.get("plant", {}), cable_length_m=cable_m)
    data["estimator"] = {"kind": "ekf"}
    data["controller"] = {"kind": "geometric", "ki_load_z": 1.0, "kp_cable": kp_cable, "kd_cable": kd_cable,
                          "adaptive": row == "adaptive"}
    data["seed"] = seed
    metrics = run_episode(scenario_from_dict(data), seed=seed).metrics

    def mm(key: str) -> float:
        return np.inf if metrics[key] is None else 1e3 * metrics[key]

    return mm("rms_error_after_settle_m"), mm("rms_xy_error_after_settle_m"), mm("rms_z_error_after_settle_m")


def main() -> None:
    cells = [(t, c, row, kp, kd, s) for t in TRAJECTORIES for c in CABLES_M for row, kp, kd in CANDIDATES
             for s in SEEDS]
    with ProcessPoolExecutor(2) as pool:
        flown = dict(zip(cells, pool.map(errors_mm, cells), strict=True))
    print("trajectory    cable  row           kp_cable kd_cable   rms    xy     z   (mm, mean of seeds 100-102)")
    for t in TRAJECTORIES:
        for c in CABLES_M:
            for row, kp, kd in CANDIDATES:
                rms, xy, z = np.mean([flown[(t, c, row, kp, kd, s)] for s in SEEDS], axis=0)
                print(f"{t:12s}  {c:4.2f}   {row:12s}  {kp:7.1f}  {kd:7.1f}  {rms:6.3f} {xy:6.3f} {z:6.3f}")


if __name__ == "__main__":
    main()
