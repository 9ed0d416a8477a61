"""Constrained MPC with reference preview (CasADi): ``kind = "mpc"``, ``model`` linear or nonlinear."""

from slungload.controllers.mpc.config import MPCConfig
from slungload.controllers.mpc.controller import MPCController

__all__ = ["MPCConfig", "MPCController"]
