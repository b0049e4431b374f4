"""The arm-level law's reference delay line (``implementation.preview`` of ``P`` samples): the
law receives the reference jet at ``t + H`` only, computes the nominal arm's inverse dynamics
there once, predicts its drives' demand from it (``preview``) and keeps it, in a ring of ``P``
slots, until ``t`` reaches it: one inverse dynamics per step, as without a preview.

A slot holds per joint ``[q, q', q'', tau_0, tau_1, tau_0', tau_1', tau_0'', tau_1'', g_0,
g_1]``: the reference and the springs' torque jet split by the tip-payload estimate ``m``,

    tau(r; m) = tau_0(r) + m tau_1(r),   g(q_d; m) = g_0(q_d) + m g_1(q_d),

which is exact: inverse dynamics is linear in a body's inertial parameters (Atkeson, An and
Hollerbach, IJRR 5(3), 1986), and the payload a point mass on the tip. So the law at ``t``
uses the estimate of ``t``, and with a preview its torques equal those of the law without one
to round-off (the jets at ``t`` from the slot written ``P`` samples ago).

The ring lives beside the law's state (``CollocatedController``, the C's ``<name>_arm_state``):
it depends on the reference only, not on a measurement, so it is not part of the loop the
coupled check linearises. After a reset every slot holds the reference at rest at the measured
link angles; a reference that moves within ``H`` of the reset is preloaded, its first ``P``
samples one by one (``preload``, the C's ``<name>_arm_preload``), as a planner has them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Values per joint in a slot (module docstring).
SLOT_PER_JOINT = 11


class Jets(NamedTuple):
    """What a slot gives at the estimate ``m``: the reference ``q, q', q''`` and the springs'
    torque ``tau, tau', tau''`` and gravity ``g`` along it (per joint)."""

    q: ca.SX
    dq: ca.SX
    ddq: ca.SX
    tau: ca.SX
    d1: ca.SX
    d2: ca.SX
    g: ca.SX


def slot_of(model: ca.Function, r: ca.SX) -> ca.SX:
    """The slot of the jet ``r`` (5 per joint): ``model`` is ``jets.reference_dynamics``'s
    ``(r, m) -> (tau, tau', tau'', g, dg/dm)``, split at ``m = 0`` and by its exact slope in
    ``m``."""
    n = r.shape[0] // 5
    m = ca.SX.sym("m")
    tau, d1, d2, g, _ = model(r, m)
    full = ca.vertcat(tau, d1, d2, g)
    slope = ca.jacobian(full, m)
    at_zero = ca.substitute(full, m, ca.SX(0.0))
    out = []
    for i in range(n):
        out += [r[5 * i], r[5 * i + 1], r[5 * i + 2]]
        for part in range(4):
            out += [at_zero[part * n + i], slope[part * n + i]]
    return ca.vertcat(*out)


def jets(slot: ca.SX, m: ca.SX) -> Jets:
    """A slot read at the estimate ``m`` (``tau = tau_0 + m tau_1``, ...)."""
    W = SLOT_PER_JOINT
    n = slot.shape[0] // W
    cols = [ca.vertcat(*[slot[W * i + c] for i in range(n)]) for c in range(W)]
    parts = [cols[3 + 2 * p] + m * cols[4 + 2 * p] for p in range(4)]
    return Jets(cols[0], cols[1], cols[2], *parts)


def reference_terms(
    model: ca.Function, r: ca.SX, m: ca.SX, n: int, preview: int
) -> tuple[Jets, ca.SX]:
    """``(jets at t, slot of t + H)``: without a preview the inverse dynamics along ``r``
    (and an empty slot); with one, the slot ``r`` carries after the jet at ``t + H``, and the
    slot of that jet (``reference_delay``)."""
    if not preview:
        tau, d1, d2, g_d, _ = model(r, m)
        return Jets(r[0::5], r[1::5], r[2::5], tau, d1, d2, g_d), ca.SX(0, 1)
    return jets(r[5 * n :], m), slot_of(model, r[: 5 * n])


def slot_function(model: ca.Function, n: int) -> ca.Function:
    """``r -> slot`` (a reset fills the ring with the slot of the reference at rest)."""
    r = ca.SX.sym("r", 5 * n)
    return ca.Function("reference_slot", [r], [slot_of(model, r)], ["r"], ["slot"])


def rest_reference(q: Any, slot: ca.Function | None = None) -> Array:
    """The law's reference input at rest at the link angles ``q``: the jet (``q``, no motion)
    and, with a preview (``slot``: ``slot_function``), the delay line's slot of that same jet."""
    r = np.zeros(5 * len(q))
    r[0::5] = q
    if slot is None:
        return r
    return np.concatenate([r, np.asarray(slot(r), dtype=np.float64).ravel()])


class Ring:
    """The delay line as the simulation keeps it: ``P`` slots and the index of the oldest,
    which ``exchange`` reads and overwrites, as the C does."""

    def __init__(self, P: int, width: int) -> None:
        self.slots = np.zeros((P, width))
        self.head = 0
        self.loaded = 0

    def fill(self, slot: Any) -> None:
        self.slots[:] = np.asarray(slot, dtype=np.float64).ravel()
        self.head = self.loaded = 0

    def load(self, slot: Any) -> None:
        """The next of the first ``P`` samples after a reset (beyond them: ignored)."""
        if self.loaded < self.slots.shape[0]:
            self.slots[(self.head + self.loaded) % self.slots.shape[0]] = np.asarray(
                slot, dtype=np.float64
            ).ravel()
            self.loaded += 1

    def oldest(self) -> Array:
        out: Array = self.slots[self.head]
        return out

    def push(self, slot: Array) -> None:
        """Overwrite the oldest slot (read this step) with the newest one."""
        self.slots[self.head] = slot
        self.head = (self.head + 1) % self.slots.shape[0]
