"""Controllers behind one interface: PD baseline, online LSPI tracker, LQR and MPC, and the
baselines PID and LQI (integral action) and geometric (Sreenath, Lee, Kumar, CDC 2013),
iterative learning control over repeated flights (kind "ilc"), and
policies from Python callables or trained networks' weights files (kind "policy", its
observation `ObservationOptions`, its network `MLPPolicy`).

Every kind is built one way, ``Controller(model, control_dt_s, options)`` with the nominal
`PlantParams`, the control period (s) and a frozen ``<Kind>Options``; a kind that builds
on another nests that kind's options (``PIDOptions.pd``, ``LQIOptions.lqr``,
``MPCOptions.lqr``, ``LSPITrackerOptions.base``, ``ILCOptions.base``). Each kind registers itself on import,
so `make_controller(kind)` and scenario files (``[controller] kind``, flat keys) find it.
"""

from slungload.controllers.base import Controller, ControllerBase, check_estimate
from slungload.controllers.geometric import GeometricController, GeometricOptions
from slungload.controllers.ilc import ILCController, ILCOptions
from slungload.controllers.lqi import LQIController, LQIOptions
from slungload.controllers.lqr import LQRController, LQROptions
from slungload.controllers.lspi import LSPIAgent, LSPIAgentOptions, LSPITracker, LSPITrackerOptions
from slungload.controllers.mlp import MLPPolicy, load_mlp_policy, save_mlp_policy
from slungload.controllers.mpc import MPCController, MPCOptions
from slungload.controllers.observation import ObservationOptions, PolicyObservation
from slungload.controllers.pd import PDController, PDOptions
from slungload.controllers.pid import PIDController, PIDOptions
from slungload.controllers.policy import PolicyController, PolicyOptions
from slungload.controllers.registry import (
    CONTROLLERS,
    ControllerContext,
    ControllerKind,
    check_controller_kind,
    controller_kind_of,
    controller_kinds,
    make_controller,
    register_controller,
)

__all__ = [
    "CONTROLLERS",
    "Controller", "ControllerBase", "ControllerContext", "ControllerKind", "GeometricController", "GeometricOptions",
    "ILCController", "ILCOptions", "LQIController",
    "LQIOptions", "LQRController", "LQROptions", "LSPIAgent", "LSPIAgentOptions",
    "LSPITracker", "LSPITrackerOptions", "MLPPolicy", "MPCController", "MPCOptions", "ObservationOptions",
    "PDController", "PDOptions", "PIDController", "PIDOptions", "PolicyController", "PolicyObservation",
    "PolicyOptions", "check_controller_kind", "check_estimate", "controller_kind_of", "controller_kinds",
    "load_mlp_policy", "make_controller", "register_controller", "save_mlp_policy",
]
