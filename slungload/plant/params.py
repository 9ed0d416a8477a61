"""Physical parameters of the quadrotor, its cable-suspended load and its flight controller.

All quantities are SI. `PlantParams` is frozen and checked on construction against the
constraint each field declares (`slungload.constraints`), so a parameter set that exists
is one the simulator can use.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Annotated, Any

from slungload.constraints import Checked, between, nonnegative, one_of, positive

__all__ = [
    "PlantParams",
    "field_names",
    "HUMMINGBIRD",
    "PRESETS",
]


@dataclass(frozen=True)
class PlantParams(Checked):
    """Quadrotor + cable-suspended point-mass load, with its onboard flight controller.

    Attributes
    ----------
    quad_mass_kg : float
        Mass of the vehicle (kg), > 0.
    load_mass_kg : float
        Mass of the point load (kg), > 0.
    cable_length_m : float
        Length ``L`` of the massless cable (m), > 0: rigid, or the unstretched length of the elastic one.
    inertia_kgm2 : tuple of 3 floats
        Diagonal of the vehicle's body-frame inertia ``J`` (kg m^2).
    arm_length_m : float
        Rotor arm, centre to rotor axis (m).
    gravity_mps2 : float
        ``g`` (m/s^2, in [0.1, 100]: the Moon's 1.6 to Jupiter's 25 and some way beyond);
        gravity is ``-g e3`` (z up).
    takeoff_mass_kg : float or None
        The mass ``m_v`` (kg) the flight controller is configured with
        (``F = m_v (a_cmd + g e3)``). ``None`` means ``quad_mass_kg + load_mass_kg``,
        i.e. the vehicle was calibrated with its load on; see `vehicle_mass_kg`.
    max_tilt_deg : float
        Tilt limit of the commanded thrust vector from vertical (deg).
    thrust_min_N : float
        Lower bound of the collective thrust (N).
    rotor_thrust_max_N : float
        Thrust one rotor can give (N); the collective limit is 4x this and the roll/pitch
        moment limit ``arm_length_m`` x this (see `moment_max_Nm`).
    yaw_moment_coeff_m : float
        Rotor drag-torque to thrust ratio ``k_m / k_f`` (m).
    attitude_bandwidth_radps : float
        Natural frequency ``w`` of the roll/pitch loop of the SO(3) controller (rad/s);
        its gains are ``J w^2`` and ``2 zeta w J`` per axis.
    attitude_damping : float
        Damping ratio ``zeta`` of the roll/pitch loop (dimensionless).
    yaw_bandwidth_radps : float
        Natural frequency of the yaw loop (rad/s), with the same damping.
    rotor_lag_s : float
        Time constant of the first-order lag of thrust and moments (s); 0 disables the
        lag states.
    quad_drag_coeff_kgpm : float
        Quadratic drag ``c |v_rel| v_rel`` of the vehicle, ``c = rho Cd A / 2`` (kg/m),
        ``v_rel`` the air velocity relative to the body.
    load_drag_coeff_kgpm : float
        The same for the load (kg/m).
    command_delay_s : float
        Transport delay of the acceleration command on its way to the flight controller
        (s), >= 0: the command it acts on is the one asked this long before (sensor-to-
        rotor latency of the radio link and autopilot). The simulator needs a whole number
        of inner steps (`slungload.plant.simulator.command_delay_steps`); 0 is no delay.
    cable_model : str
        ``"rigid"`` (the default and the reference: the inextensible cable of
        `slungload.plant.dynamics`) or ``"elastic"``: a spring-damper that pulls only when
        stretched, the load flying free while it is slack (`slungload.plant.elastic_cable`).
    cable_stiffness_Npm : float
        Spring constant ``k = EA / L`` of the elastic cable (N/m), > 0. The default 1e4 N/m is
        ``EA = 6.2 kN`` at the preset's 0.62 m, a 1 mm line of a stiff polymer (nylon, E about
        3 GPa, gives 3.8e3 N/m). Unused with the rigid cable.
    cable_damping_Nspm : float
        Damping ``c`` of the elastic cable's stretch rate (N s/m), >= 0. The default 2 N s/m is
        a damping ratio ``c / (2 sqrt(k mu))`` of about 0.05 for the default stiffness and the
        preset (``mu`` the reduced mass; an assumption, no source): undamped, each jump of the
        flight controller's thrust rings the cable's axial mode on and on. Unused with the
        rigid cable.

    Sources: mass, inertia and arm of the AscTec Hummingbird as in RotorPy's
    ``hummingbird_params`` (which cite a UNM thesis); load 0.045 kg and cable 0.62 m as
    in the LSPI slung-load experiment of Palunko, Faust, Cruz, Tapia, Fierro, "A
    reinforcement learning approach towards autonomous suspended load manipulation using
    aerial robots", ICRA 2013.
    Assumptions (no source): rotor thrust limit 3.5 N (thrust-to-weight about 2.6 with
    the load), tilt limit 35 deg, attitude bandwidth 30 rad/s, drag ``0.5 rho Cd A``
    with Cd A = 0.03 m^2 for the vehicle and a 2 cm sphere (Cd = 0.47) for the load.
    """

    quad_mass_kg: Annotated[float, positive()] = 0.5
    load_mass_kg: Annotated[float, positive()] = 0.045
    cable_length_m: Annotated[float, positive()] = 0.62
    inertia_kgm2: Annotated[tuple[float, float, float], positive()] = (3.65e-3, 3.68e-3, 7.03e-3)
    arm_length_m: Annotated[float, positive()] = 0.17
    gravity_mps2: Annotated[float, between(0.1, 100.0, low_open=False, high_open=False)] = 9.81
    takeoff_mass_kg: Annotated[float | None, positive()] = None
    max_tilt_deg: Annotated[float, between(0.0, 90.0)] = 35.0
    thrust_min_N: Annotated[float, nonnegative()] = 0.5
    rotor_thrust_max_N: Annotated[float, positive()] = 3.5
    yaw_moment_coeff_m: Annotated[float, positive()] = 0.0244
    attitude_bandwidth_radps: Annotated[float, positive()] = 30.0
    attitude_damping: Annotated[float, positive()] = 0.9
    yaw_bandwidth_radps: Annotated[float, positive()] = 10.0
    rotor_lag_s: Annotated[float, nonnegative()] = 0.0
    quad_drag_coeff_kgpm: Annotated[float, nonnegative()] = 0.0184
    load_drag_coeff_kgpm: Annotated[float, nonnegative()] = 3.6e-4
    command_delay_s: Annotated[float, nonnegative()] = 0.0
    cable_model: Annotated[str, one_of("rigid", "elastic")] = "rigid"
    cable_stiffness_Npm: Annotated[float, positive()] = 1.0e4
    cable_damping_Nspm: Annotated[float, nonnegative()] = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.thrust_min_N >= self.thrust_max_N:
            raise ValueError(
                f"thrust_min_N ({self.thrust_min_N}) must be below the thrust limit "
                f"4 * rotor_thrust_max_N = {self.thrust_max_N}"
            )

    @property
    def vehicle_mass_kg(self) -> float:
        """Take-off mass ``m_v`` used by the flight controller (kg)."""
        if self.takeoff_mass_kg is not None:
            return self.takeoff_mass_kg
        return self.quad_mass_kg + self.load_mass_kg

    @property
    def total_mass_kg(self) -> float:
        """True mass of vehicle plus load (kg)."""
        return self.quad_mass_kg + self.load_mass_kg

    @property
    def thrust_max_N(self) -> float:
        """Collective thrust limit, four rotors at full thrust (N)."""
        return 4.0 * self.rotor_thrust_max_N

    @property
    def moment_max_Nm(self) -> tuple[float, float, float]:
        """Body moment limits (roll, pitch, yaw) in N m, one rotor pair at full differential."""
        roll_pitch = self.arm_length_m * self.rotor_thrust_max_N
        yaw = 2.0 * self.yaw_moment_coeff_m * self.rotor_thrust_max_N
        return (roll_pitch, roll_pitch, yaw)

    @property
    def attitude_gains(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """``(k_R, k_Omega)`` per body axis of the SO(3) controller (N m/rad, N m s/rad)."""
        bw = (self.attitude_bandwidth_radps, self.attitude_bandwidth_radps, self.yaw_bandwidth_radps)
        (jx, jy, jz), (wx, wy, wz), c = self.inertia_kgm2, bw, 2.0 * self.attitude_damping
        return (jx * wx * wx, jy * wy * wy, jz * wz * wz), (c * jx * wx, c * jy * wy, c * jz * wz)

    def replace(self, **changes: Any) -> PlantParams:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes : object
            Field names and their new values; an unknown name raises `ValueError`.

        Returns
        -------
        PlantParams
            The copy.
        """
        unknown = sorted(set(changes) - set(field_names()))
        if unknown:
            raise ValueError(f"PlantParams has no field {unknown[0]!r}")
        return dataclasses.replace(self, **changes)


def field_names() -> tuple[str, ...]:
    """The names a user may set on `PlantParams`.

    Returns
    -------
    tuple of str
        Scenario ``[plant]`` and ``[model]`` keys.
    """
    return tuple(f.name for f in dataclasses.fields(PlantParams))


HUMMINGBIRD = PlantParams()
"""AscTec Hummingbird class vehicle with the 45 g load on a 62 cm cable (see `PlantParams`)."""

PRESETS: dict[str, PlantParams] = {"hummingbird": HUMMINGBIRD}
