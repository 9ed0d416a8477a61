"""What docs/conf.py hands sphinx-gallery: the order of the examples and the scraper that
shows their figures.

The package draws on `matplotlib.figure.Figure` objects without pyplot (it never picks a
backend), and `slungload reproduce` and study reports write PNG files, so sphinx-gallery's
matplotlib scraper, which collects pyplot's figures, would see none of them. `held_figures`
shows what an example holds in its variables instead.
"""

from __future__ import annotations

import shutil
import weakref
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

ORDER = ("run_a_scenario.py", "study_and_report.py", "own_controller.py", "python_control_loop.py",
         "random_policy.py", "lspi_agent.py", "reproduce_quick.py")
"""The gallery's examples in reading order (a file missing from the list is an error)."""


class ExampleOrder:
    """Sort key of `ORDER` (sphinx-gallery's ``within_subsection_order``)."""

    def __init__(self, src_dir: str) -> None:
        self.src_dir = src_dir

    def __call__(self, filename: str) -> int:
        if filename not in ORDER:
            raise ValueError(f"examples/{filename} is not in docs/gallery_support.py ORDER")
        return ORDER.index(filename)

    def __repr__(self) -> str:
        # sphinx-gallery compares the configuration between builds by repr.
        return f"ExampleOrder({ORDER})"


class HeldFigures:
    """After each code block, show every figure an example's variables hold that was not
    shown before: a `matplotlib.figure.Figure` not managed by pyplot (pyplot's figures are
    the matplotlib scraper's), or the `pathlib.Path` of a PNG file."""

    def __init__(self) -> None:
        self._shown: weakref.WeakSet[Figure] = weakref.WeakSet()
        self._files: set[tuple[str, int]] = set()

    def __repr__(self) -> str:
        return "HeldFigures()"

    def __call__(self, block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
        images = []
        for value in list(block_vars["example_globals"].values()):
            if isinstance(value, Figure) and value.canvas.manager is None and value not in self._shown:
                self._shown.add(value)
                images.append(next(block_vars["image_path_iterator"]))
                value.savefig(images[-1])
            elif isinstance(value, Path) and value.suffix == ".png" and value.is_file():
                key = (str(value.resolve()), value.stat().st_mtime_ns)
                if key not in self._files:
                    self._files.add(key)
                    images.append(next(block_vars["image_path_iterator"]))
                    shutil.copyfile(value, images[-1])
        return figure_rst(images, gallery_conf["src_dir"])


held_figures = HeldFigures()
