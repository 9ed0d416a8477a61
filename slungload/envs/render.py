"""Frames of an episode for `SlungLoadEnv.render`: the vehicle, the cable, the load, the load
reference and the load's trail, in a side view (x, z) and a top view (x, y).

Drawn on a matplotlib `Figure` with its Agg canvas (no pyplot, no global state), so that
``render_mode = "rgb_array"`` works headless and in worker processes; ``"human"`` shows
the same frames in a pyplot window (`show_frame`, the one place pyplot is imported).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["SceneRenderer", "show_frame"]

_TRAIL_STEPS = 150
"""Steps of the load's trail drawn (3 s at 50 Hz)."""


class SceneRenderer:
    """Draws frames of one scenario's flights.

    Parameters
    ----------
    reference_path_m : numpy.ndarray
        The load reference's positions over the episode (k, 3) m: drawn as a thin line, and
        (with a margin of `margin_m`) the views' extent.
    width_px, height_px : int
        The frame's size.
    margin_m : float
        Room around the reference path, m (the vehicle flies a cable length above it).
    """

    def __init__(self, reference_path_m: np.ndarray, width_px: int = 640, height_px: int = 320,
                 margin_m: float = 1.0) -> None:
        path = np.asarray(reference_path_m, dtype=float).reshape(-1, 3)
        dpi = 80
        self.figure = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        low, high = path.min(axis=0) - margin_m, path.max(axis=0) + margin_m
        high[2] += margin_m  # the vehicle flies above the load
        side, top = self.figure.subplots(1, 2)
        self._views: list[tuple[Any, tuple[int, int], dict[str, Any]]] = []
        for axes, (a, b), title in ((side, (0, 2), "side (x, z)"), (top, (0, 1), "top (x, y)")):
            axes.set_xlim(low[a], high[a])
            axes.set_ylim(low[b], high[b])
            axes.set_aspect("equal", adjustable="box")
            axes.set_title(title, fontsize=9)
            axes.tick_params(labelsize=7)
            axes.plot(path[:, a], path[:, b], color="0.8", lw=1.0)
            artists = {
                "trail": axes.plot([], [], color="tab:blue", lw=1.0, alpha=0.6)[0],
                "cable": axes.plot([], [], color="0.2", lw=1.2)[0],
                "reference": axes.plot([], [], "x", color="tab:red", ms=7)[0],
                "load": axes.plot([], [], "o", color="tab:blue", ms=6)[0],
                "vehicle": axes.plot([], [], "s", color="0.1", ms=9, mfc="none", mew=1.5)[0],
            }
            self._views.append((axes, (a, b), artists))
        self._time = self.figure.text(0.01, 0.01, "", fontsize=8)

    def frame(self, t_s: float, vehicle_m: np.ndarray, load_m: np.ndarray, reference_m: np.ndarray,
              trail_m: np.ndarray) -> np.ndarray:
        """One frame.

        Parameters
        ----------
        t_s : float
            The time shown, s.
        vehicle_m, load_m, reference_m : numpy.ndarray
            The vehicle's and the load's true positions and the load reference (3,) m.
        trail_m : numpy.ndarray
            The load's past positions (k, 3) m, oldest first (the last `_TRAIL_STEPS` are drawn).

        Returns
        -------
        numpy.ndarray
            (height_px, width_px, 3) uint8 RGB.
        """
        trail = np.asarray(trail_m, dtype=float).reshape(-1, 3)[-_TRAIL_STEPS:]
        for _, (a, b), artists in self._views:
            artists["trail"].set_data(trail[:, a], trail[:, b])
            artists["cable"].set_data([vehicle_m[a], load_m[a]], [vehicle_m[b], load_m[b]])
            artists["reference"].set_data([reference_m[a]], [reference_m[b]])
            artists["load"].set_data([load_m[a]], [load_m[b]])
            artists["vehicle"].set_data([vehicle_m[a]], [vehicle_m[b]])
        self._time.set_text(f"t = {t_s:.2f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


class _Window:
    """A pyplot window showing frames (render_mode ``"human"``)."""

    def __init__(self) -> None:
        import matplotlib.pyplot as plt  # only a window needs pyplot and an interactive backend

        self.plt = plt
        self.figure = plt.figure("slungload")
        self.image: Any = None

    def show(self, frame: np.ndarray, fps: float) -> None:
        if self.image is None or not self.plt.fignum_exists(self.figure.number):
            self.figure = self.plt.figure("slungload")
            self.figure.clear()
            axes = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
            axes.set_axis_off()
            self.image = axes.imshow(frame)
        else:
            self.image.set_data(frame)
        self.plt.pause(1.0 / fps)

    def close(self) -> None:
        self.plt.close(self.figure)


def show_frame(window: Any, frame: np.ndarray, fps: float) -> Any:
    """Show `frame` in a pyplot window (made on the first call), paced at `fps`.

    Parameters
    ----------
    window : object or None
        What the previous call returned (None the first time).
    frame : numpy.ndarray
        An RGB frame (`SceneRenderer.frame`).
    fps : float
        Frames a second.

    Returns
    -------
    object
        The window, for the next call; ``close()`` closes it.
    """
    shown = window if window is not None else _Window()
    shown.show(frame, fps)
    return shown
