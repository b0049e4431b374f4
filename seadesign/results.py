"""Shared interfaces of the closed-loop simulation: controllers and the simulation result.

Signal conventions (per joint, in spec order, SI units):

* measurement ``y``: ``[qJ, qJ', qm, qm']`` for joint 0, then joint 1, ... (length ``4 n``);
* reference ``r``: 5 values per joint (length ``5 n``): position joints ``q_ref`` and its first
  four derivatives; force joints ``tau_ref, tau_ref', tau_ref''`` and two zeros;
* output ``u``: motor torque per joint (length ``n``), N m, after saturation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class Controller(Protocol):
    """A discrete-time controller for all joints of a spec, stepped once per sample time."""

    name: str
    n_joints: int
    sample_time: float

    def reset(self, y: Array) -> None:
        """Initialise the internal state from a first measurement (no disturbance assumed)."""

    def step(self, y: Array, r: Array) -> Array:
        """One sample: measurement and reference in, saturated motor torques out."""

    def estimates(self) -> Array | None:
        """Disturbance estimates after the last step, ``[tau_m, tau_m', tau_m'', tau_mm,
        tau_mm', tau_mm'']`` per joint (N m, N m/s, N m/s^2), or None if it has none."""


def internals(controller: object) -> dict[str, Array] | None:
    """A controller's internal signals after its last step, if it has any to show: an optional
    ``internals()`` method returning ``{name: per-joint values (n,)}`` with the same names at
    every step (an outer loop's torque references, set points, estimates of the load). The
    simulation records them (``SimulationResult.internals``) and the rerun trace logs them."""
    fn = getattr(controller, "internals", None)
    return None if fn is None else dict(fn())


@dataclass(frozen=True)
class SimulationResult:
    """Everything a closed-loop run recorded, sampled at the controller's instants ``t``.

    Shapes: ``N`` samples, ``n`` joints. ``controlled`` is the link angle (position joints, rad)
    or the spring torque ``k (qJ - qm)`` (force joints, N m) of the actual plant;
    ``measured_controlled`` the same computed from the measurement ``y``.
    """

    scenario: str
    controller: str
    joint_names: tuple[str, ...]
    modes: tuple[str, ...]  # "position" | "force" per joint
    t: Array  # (N,)
    reference: Array  # (N, n)
    controlled: Array  # (N, n)
    measured_controlled: Array  # (N, n)
    motor_torque: Array  # (N, n), applied (saturated)
    saturated: NDArray[np.bool_]  # (N, n)
    y: Array  # (N, 4n) measurements given to the controller
    x: Array  # (N, 4n) true [qJ, qJ', qm, qm'] per joint
    disturbance: Array  # (N, 2n) true matched, mismatched torque per joint (Eqs. 3-4), N m
    estimate: Array | None  # (N, 6n) controller's estimates (see Controller.estimates)
    points: Array  # (N, n + 1, 2) base, joints and tip positions in the plane, m
    contact_force: Array  # (N, 2) force of the ball on the tip, N (zeros without contact)
    ball: tuple[float, float, float] | None = None  # (x, y, radius) of the ball, m
    settle_time: float = 0.0  # start of the window the error metrics use, s
    wall_time: float = 0.0
    plant_steps_per_sample: int = 1
    info: dict[str, float] = field(default_factory=dict)
    #: (N, 5n) the reference given to the controller (with a preview: the jets at t + preview)
    r: Array | None = None
    internals: dict[str, Array] = field(default_factory=dict)  # name -> (N, n), see internals()
    contact_normal_force: Array | None = None  # (N,) contact force along the ball's normal, N
    contact_force_reference: Array | None = None  # (N,) the scenario's contact_force, N
    # (N, n) the motor torque exact tracking of the reference needs on this plant
    # (``sim.demand.drive_demand``; NaN for joints of an arm not all in position mode), and
    # each joint's torque limit (inf: none)
    demand: Array | None = None
    torque_limit: Array | None = None

    @property
    def error(self) -> Array:
        return np.asarray(self.controlled - self.reference, dtype=np.float64)
