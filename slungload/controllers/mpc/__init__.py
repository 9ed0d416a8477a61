"""Constrained MPC with reference preview (CasADi): ``kind = "mpc"``, ``model`` linear or nonlinear,
optionally offset-free and with the identified actuator response."""

from slungload.controllers.mpc.actuator import ActuatorModel, ActuatorStates, identify_actuator
from slungload.controllers.mpc.config import MPCOptions
from slungload.controllers.mpc.controller import MPCController
from slungload.controllers.mpc.disturbance import DisturbanceObserver
from slungload.controllers.mpc.prediction import AxisPrediction, detectability_rank

__all__ = ["ActuatorModel", "ActuatorStates", "AxisPrediction", "DisturbanceObserver", "MPCController", "MPCOptions",
           "detectability_rank", "identify_actuator"]
