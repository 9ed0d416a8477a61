"""slungload: quadrotor with a cable-suspended load, online LSPI and model-based baselines."""

__version__ = "0.1.0"
