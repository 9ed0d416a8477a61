"""
Reproduce the paper, quickly
============================

``slungload reproduce`` flies every protocol of the simulation results of Palunko, Faust,
Cruz, Tapia and Fierro (ICRA 2013), judges each claim against the base with learning off
on the same seeds, and writes ``claims.md``, ``numbers.json`` and the paper's figures.
``slungload reproduce --quick --out results/reproduce-quick`` is the reduced check run
here through the Python API (2 seeds, 1 learning episode, 30 s flights, 1,000 timed
steps): it exercises the whole protocol in seconds, and its verdicts are not the paper's
claims (the full protocol, ``slungload reproduce``: 10 seeds, 4 learning episodes, the
scenarios' 40 s, 10,000 timed steps).
"""

# %%
# Run it
# ------

import tempfile
from pathlib import Path

from slungload.studies.reproduce.pipeline import ReproduceOptions, reproduce

out = Path(tempfile.mkdtemp()) / "reproduce-quick"
rep = reproduce(out, ReproduceOptions.quick())
print(f"{rep.flights} flights in {rep.wall_s:.1f} s; reduced: {rep.options.reduced}")

# %%
# The claims
# ----------
# Each claim with its verdict: whether it holds for the learner, and whether it holds
# for the base too (then learning is not what makes it hold). ``claims.md`` has the
# numbers behind each.

for claim in rep.claims:
    print(f"{claim.verdict}: {claim.claim} [{claim.where}]")

# %%
# The figures
# -----------
# Fig. 4 of the paper: the online learner on the line against its base.

fig4 = out / "figures" / "fig4_paper_line_online.png"

# %%
# Fig. 6: a cable change at t = 20 s under sensor noise.

fig6 = out / "figures" / "fig6_noise_cable.png"
