"""slungload: quadrotor with a cable-suspended load, online LSPI and model-based baselines."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from slungload.closed_loop import simulate

__version__ = "0.1.0"

__all__ = ["simulate"]


def __getattr__(name: str) -> object:
    # `slungload.simulate` is resolved on first use, so that importing a lower layer
    # (`slungload.plant`, `slungload.controllers`) does not import the closed loop and,
    # through it, the estimators.
    if name == "simulate":
        from slungload.closed_loop import simulate

        return simulate
    raise AttributeError(f"module 'slungload' has no attribute {name!r}")
