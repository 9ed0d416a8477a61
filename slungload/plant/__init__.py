"""Nonlinear quadrotor with a cable-suspended load: parameters, dynamics, flight controller,
sensors, disturbances, the elastic cable, the simulator and the per-axis linear model (also as one three-axis
linear plant, a python-control `StateSpace` and a pure simulation)."""

from slungload.plant.disturbances import DRYDEN_LIGHT, DRYDEN_MODERATE, PlantEvent, WindModel, WindParams, apply_event
from slungload.plant.dynamics import (
    STATE_SIZE,
    cable_from_swing,
    cable_tension,
    hover_state,
    mechanical_energy_J,
    quad_position,
    quad_velocity,
    state_derivative,
    swing_angles,
)
from slungload.plant.elastic_cable import ELASTIC_STATE_NAMES, ElasticStepper
from slungload.plant.flight_controller import flight_controller
from slungload.plant.integrator import ControlStepper, rk4_step
from slungload.plant.linear_model import LinearModel, horizontal_axis_model, vertical_axis_model, zero_order_hold
from slungload.plant.linear_plant import (
    COMMAND_SIGNALS,
    LINEAR_STATES,
    MOTION_SIGNALS,
    LinearPlant,
    horizontal_axis_statespace,
    linear_outputs,
    linear_plant,
    linear_plant_statespace,
    simulate_linear,
    vertical_axis_statespace,
)
from slungload.plant.params import HUMMINGBIRD, PRESETS, PlantParams
from slungload.plant.sensors import Observation, SensorNoise, Sensors
from slungload.plant.simulator import DivergenceLimits, Plant, inner_steps_per_control_step

__all__ = [
    "COMMAND_SIGNALS", "DRYDEN_LIGHT", "DRYDEN_MODERATE", "ELASTIC_STATE_NAMES",
    "HUMMINGBIRD", "LINEAR_STATES", "MOTION_SIGNALS", "PRESETS", "STATE_SIZE", "ControlStepper",
    "DivergenceLimits", "ElasticStepper", "LinearModel", "LinearPlant",
    "Observation", "Plant", "PlantEvent", "PlantParams", "SensorNoise", "Sensors", "WindModel",
    "WindParams", "apply_event", "cable_from_swing", "cable_tension", "flight_controller",
    "horizontal_axis_model", "horizontal_axis_statespace", "hover_state", "linear_outputs", "linear_plant",
    "linear_plant_statespace", "inner_steps_per_control_step", "mechanical_energy_J",
    "quad_position", "quad_velocity", "rk4_step", "simulate_linear", "state_derivative",
    "swing_angles", "vertical_axis_model", "vertical_axis_statespace", "zero_order_hold",
]
