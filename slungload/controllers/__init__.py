"""Controllers behind one interface: PD baseline, online LSPI tracker, LQR and MPC, and the
baselines PID and LQI (integral action) and geometric (Sreenath, Lee, Kumar, CDC 2013), and
policies from Python callables (kind "policy").

Each kind registers itself on import, so `make_controller(kind)` and scenario files
(``[controller] kind``) find it.
"""

from slungload.controllers.base import Controller, check_estimate
from slungload.controllers.geometric import GeometricController, GeometricOptions
from slungload.controllers.lqi import LQIController, LQIOptions
from slungload.controllers.lqr import LQRController, LQRWeights
from slungload.controllers.lspi import LSPIAgent, LSPIConfig, LSPITracker, LSPITrackerConfig
from slungload.controllers.mpc import MPCConfig, MPCController
from slungload.controllers.pd import PDController, PDGains
from slungload.controllers.pid import PIDController, PIDOptions
from slungload.controllers.policy import PolicyController, PolicyOptions
from slungload.controllers.registry import (
    CONTROLLERS,
    ControllerContext,
    check_controller_kind,
    controller_kinds,
    make_controller,
    register_controller,
)

__all__ = [
    "CONTROLLERS",
    "Controller", "ControllerContext", "GeometricController", "GeometricOptions", "LQIController", "LQIOptions",
    "LQRController", "LQRWeights", "LSPIAgent", "LSPIConfig",
    "LSPITracker", "LSPITrackerConfig", "MPCConfig", "MPCController",
    "PDController", "PDGains", "PIDController", "PIDOptions", "PolicyController", "PolicyOptions",
    "check_controller_kind", "check_estimate",
    "controller_kinds",
    "make_controller", "register_controller",
]
