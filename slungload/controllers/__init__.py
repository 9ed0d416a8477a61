"""Controllers behind one interface: PD baseline (more kinds register themselves here)."""

from slungload.controllers.base import Controller
from slungload.controllers.lqr import LQRController, LQRWeights
from slungload.controllers.pd import PDController, PDGains
from slungload.controllers.registry import ControllerContext, controller_kinds, make_controller, register_controller

__all__ = [
    "Controller", "ControllerContext", "LQRController", "LQRWeights", "PDController", "PDGains", "controller_kinds",
    "make_controller", "register_controller",
]
