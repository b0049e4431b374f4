"""The arm-level gains synth designs: every gain of ``spec.arm_control.DESIGNED`` that
``robot.control`` leaves out, chosen so that the coupled sampled loop (``loop``: sampling, the
delays, the velocity estimators, gravity's stiffness, the payloads) holds its least damping
ratio at ``robot.control.min_damping`` (at least ``DAMPING_FLOOR``) plus ``DAMPING_MARGIN`` on
the nominal arm and on the corners of the tolerance box (``gain_models``), with the motor PD
stiff enough for the energy certificate (``energy``).

The search (multi-model, in the spirit of Apkarian and Noll, IEEE TAC 51(1), 2006, the method
behind MATLAB's ``systune``): the free gains are normalised to ``u in [0, 1]^d`` over the
ranges of ``SPACE`` (log-scaled where a gain spans decades) and

    maximise   min(zeta_nominal(u), goal) + CORNER_WEIGHT min(zeta_corners(u), goal)
               - REGULARISATION ||u - u0||^2

with ``zeta_nominal``/``zeta_corners`` the least damping ratio over the nominal arm's loops and
over the corners' (``gain_models``), and ``u0`` the default gains (a stiff motor
PD, ``Kp = 3 k``, damping 0.7, no lag, no injected damping): among the gains that reach the
goal, the nearest to the defaults, the nominal arm first. The objective is nonsmooth (a
minimum of eigenvalue functions): it is searched on an active set of loops by sequential
linear programming on the eigenvalues' sensitivities (``gain_search``), from the defaults and
the best points of a Sobol sample, checked on the whole bank after each round, the worst loops
added, until the bank holds or ``MAX_ROUNDS``.
Accepted: the nominal arm's loops at ``robot.control.min_damping`` and every corner's stable
(``GainDesign.warnings`` says where a corner is below the requirement: a drawn plant there fails
verify's ``coupled[...]``); else refused with the assumption to relax. The engineering notes
compare this with a modal rule (Rayleigh damping set from the links'
locked-motor band) that does not reach planar3's requirement.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import Model, ParametricLaw, model_bank
from seadesign.design.arm.gain_search import DAMPING_MARGIN, Search
from seadesign.design.arm.gain_space import SPACE, Space
from seadesign.design.arm.law import CollocatedGains, LawParts
from seadesign.errors import DesignError
from seadesign.spec.arm_control import ArmControl
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: The least damping the design aims at when the spec requires less (or only stability).
DAMPING_FLOOR = 0.05


@dataclass(frozen=True)
class GainDesign:
    """The designed ``robot.control`` (``settings``: every gain), which gains were ``designed``,
    the least damping reached on the bank and the requirement, the loop that binds, the gains
    at the end of their range, and the cost."""

    settings: dict[str, Any]
    designed: tuple[str, ...]
    least_damping: float
    required: float
    goal: float
    binding: str
    at_bound: tuple[str, ...]
    corner_damping: float | None  # None: the spec declares no tolerance box
    #: The payload step's weighted peak error (``gain_performance``) before and after the
    #: second stage (``gain_refine``); None: no position scenario carries a payload.
    payload_error: tuple[float, float] | None
    #: Each joint's rms torque the angle measurements' errors command (N m, ``gain_noise``).
    noise_torque: tuple[float, ...]
    warnings: tuple[str, ...]
    loops: int
    evaluations: int
    #: Wall time of the design (s): printed, not recorded (``document`` leaves it out, so that
    #: design.json is byte-identical for the same spec); nan where read back from a document.
    seconds: float = math.nan

    def summary(self) -> str:
        gains = ", ".join(f"{k} {self.settings[k]:.4g}" for k in self.designed)
        bound = f"; at the end of their range: {', '.join(self.at_bound)}" if self.at_bound else ""
        return (
            f"designed {gains}: least damping {self.least_damping:.3g} on the nominal arm, "
            + (
                "no tolerance box declared (actual.uncertainty)"
                if self.corner_damping is None
                else f"{self.corner_damping:.3g} at the tolerance corners"
            )
            + f" ({self.loops} loops; required {self.required:g}, aimed at {self.goal:g}); "
            f"binding: {self.binding}{bound}{self._error()}; noise torque "
            + "/".join(f"{x:.3g}" for x in self.noise_torque)
            + " N m rms"
        )

    def _error(self) -> str:
        if self.payload_error is None:
            return ""
        before, after = self.payload_error
        return (
            f"; payload step's peak link error (linearised, worst loaded posture) {after:.3g} "
            f"of max_error ({before:.3g} before the error stage)"
        )

    def document(self) -> dict[str, Any]:
        """The record in design.json: every field but the wall time."""
        out = dataclasses.asdict(self)
        del out["seconds"]
        return out


class ArmDesignError(DesignError):
    """No gains of the family hold the spec's arm-level requirement (``robot.control``)."""

    def __init__(self, message: str, diagnosis: str = "") -> None:
        super().__init__("robot.control", message, diagnosis)
        text = f"robot.control: {message}"
        self.args = (text + (f"\n  diagnosis: {diagnosis}" if diagnosis else ""),)

    def __str__(self) -> str:
        return str(self.args[0])


_CACHE: dict[str, GainDesign] = {}


def _key(spec: Spec) -> str:
    """What the design depends on: the spec without its joints' modes (a scenario's spec in
    another mode designs the same arm law), and the URDF's text."""
    data = json.loads(json.dumps(spec.data, default=str))
    for j in data.get("joints", []):
        j.pop("mode", None)
    text = json.dumps(data, sort_keys=True) + (spec.urdf.text if spec.urdf else "")
    return hashlib.sha256(text.encode()).hexdigest()


def collocated_control(spec: Spec) -> ArmControl:
    """``robot.control`` with every gain set: the spec's, and the designed ones where it leaves
    them out (``design_gains``, once per spec and process)."""
    given = ArmControl.of(spec.data)
    if not given.free:
        return given
    return dataclasses.replace(given, **{k: gain_design(spec).settings[k] for k in given.free})


def collocated_gains(spec: Spec) -> CollocatedGains:
    """The law's gains (``law.CollocatedGains``) from ``collocated_control``."""
    return CollocatedGains.of(spec, collocated_control(spec))


def spec_with_control(spec: Spec, settings: dict[str, Any]) -> Spec:
    """The spec with ``robot.control`` replaced by ``settings`` (a design document's: every
    gain set, so that nothing is designed again)."""
    from seadesign.spec.spec import validate_spec

    data = json.loads(json.dumps(spec.data))
    data["robot"]["control"] = {k: v for k, v in settings.items() if v is not None}
    out = validate_spec(data, spec.source, spec.urdf.text if spec.urdf else None)
    return dataclasses.replace(out, source=spec.source)


def designed_spec(spec: Spec) -> Spec:
    """The spec with every gain of ``robot.control`` set (``collocated_control``): what a
    worker process or the exported C is given, so that it does not design again."""
    given = ArmControl.of(spec.data)
    if not given.collocated or not given.free:
        return spec
    return spec_with_control(spec, dataclasses.asdict(collocated_control(spec)))


def gain_design(spec: Spec) -> GainDesign:
    """``design_gains``, cached per spec (``_key``)."""
    key = _key(spec)
    if key not in _CACHE:
        _CACHE[key] = design_gains(spec)
    return _CACHE[key]


def design_gains(spec: Spec) -> GainDesign:
    """The search of the module docstring. Raises ``ArmDesignError`` (with what to relax)
    when the best gains found leave a loop of the bank below ``robot.control.min_damping`` or
    unstable."""
    t0 = time.perf_counter()
    given = ArmControl.of(spec.data)
    free = given.free
    parts = LawParts(
        lag=given.lag_frequency is None or given.lag_frequency > 0.0,
        payload=given.payload_gain is None or given.payload_gain > 0.0,
        rayleigh=_free_or_positive(given.rayleigh_alpha) or _free_or_positive(given.rayleigh_beta),
    )
    law = ParametricLaw(spec, given, free, parts)
    bank = model_bank(spec, law)
    from seadesign.design.arm.gain_models import locked_link_modes

    space = Space(free, locked_link_modes(spec, bank), _stiffness_floor(spec, given))
    required = given.min_damping
    goal = max(required, DAMPING_FLOOR) + DAMPING_MARGIN
    search = Search(spec, law, bank, space, goal)
    u, error = _refine(spec, law, search, search.run(), required)
    (zeta, worst), (corner_zeta, corner_worst) = search.bank_damping(u)
    corners = any(not m.nominal for m in bank)
    settings = {**given.given(), **dict(zip(free, map(float, space.theta(u)), strict=True))}
    if zeta < required or zeta <= 0.0 or corner_zeta <= 0.0:
        z, m = (zeta, worst) if zeta < required or zeta <= 0.0 else (corner_zeta, corner_worst)
        from seadesign.design.arm.gain_limits import explain, least_damped_mode

        cause = explain(spec, least_damped_mode(spec, law, m, space.theta(u)))
        raise ArmDesignError(
            f"no gains of the collocated family hold the coupled sampled loop stable at least "
            f"damping {required:g} (best found {z:.3g}, {_describe(m)})",
            "; ".join(d for d in (cause, search.diagnosis(u, required)) if d),
        )
    noise = _noise_torque(spec, law, search.bank, space.theta(u))
    warnings = _warnings(spec, noise, (corner_zeta, corner_worst), required)
    return GainDesign(
        settings=settings,
        designed=free,
        least_damping=zeta,
        required=required,
        goal=goal,
        binding=_describe(worst if zeta <= corner_zeta else corner_worst),
        at_bound=space.at_bound(u),
        corner_damping=corner_zeta if corners else None,
        payload_error=error,
        noise_torque=noise,
        warnings=warnings,
        loops=len(bank),
        evaluations=search.evaluations,
        seconds=time.perf_counter() - t0,
    )


def _refine(
    spec: Spec, law: ParametricLaw, search: Search, u: Array, required: float
) -> tuple[Array, tuple[float, float] | None]:
    """The second stage (``gain_refine``) from the first's ``u``, where a position scenario
    carries a payload or the noise torque passes a limit; the gains and the weighted peak
    error before and after (None without a payload step)."""
    from seadesign.design.arm.gain_noise import noise_loops, noise_ratios
    from seadesign.design.arm.gain_performance import payload_steps
    from seadesign.design.arm.gain_refine import Refinement

    if not search.space.free or not _holds(search, u, required):
        return u, None  # nothing to refine, or a refusal follows
    steps = payload_steps(spec, law)
    loops = noise_loops(spec, search.bank)
    noisy = loops is not None and (
        noise_ratios(spec, law, loops, search.space.theta, u, None).worst > 1.0
    )
    if not steps and not noisy:
        return u, None
    refined = Refinement(search, steps, loops).run(u)
    return refined.u, (refined.before, refined.after) if steps else None


def _holds(search: Search, u: Array, required: float) -> bool:
    """The first stage's gains hold the requirement on the bank (its nominal loops, and every
    corner stable)."""
    values = search.bank_values(u)
    nominal = np.array([m.nominal for m in search.bank])
    return bool(values[nominal].min() >= required and values.min() > 0.0)


def _noise_torque(
    spec: Spec, law: ParametricLaw, bank: list[Model], theta: Array
) -> tuple[float, ...]:
    """Each joint's rms noise torque under ``theta`` (``gain_noise``; zeros without limits)."""
    from seadesign.design.arm.gain_noise import noise_loops, noise_torques

    loops = noise_loops(spec, bank)
    if loops is None:
        return tuple(0.0 for _ in spec.joints)
    return tuple(float(x) for x in noise_torques(spec, law, loops, theta))


def _warnings(
    spec: Spec, noise: tuple[float, ...], corner: tuple[float, Model], required: float
) -> tuple[str, ...]:
    """The corners below the requirement, and a noise torque over a limit."""
    from seadesign.design.arm.gain_noise import noise_warning

    out = []
    zeta, worst = corner
    if zeta < required:
        out.append(
            f"robot.control: the tolerance box's corners reach least damping {zeta:.3g} "
            f"< min_damping {required:g} ({_describe(worst)}): a plant drawn there "
            "fails verify's coupled[...]; narrow actual.uncertainty or lower min_damping"
        )
    text = noise_warning(spec, np.array(noise))
    if text is not None:
        out.append(text)
    return tuple(out)


def _free_or_positive(x: Any) -> bool:
    return x is None or x > 0.0


def _describe(m: Model) -> str:
    """Where a loop is: its corner, posture, payload and delay."""
    corner = "nominal arm" if m.nominal else f"corner {m.corner}"
    q = ", ".join(f"{x:.3g}" for x in m.posture.q)
    return (
        f"{corner} at q = ({q}), payload {float(np.sum(m.posture.payload)):.3g} kg, "
        f"delay {1e3 * m.delay:.3g} ms"
    )


def _stiffness_floor(spec: Spec, given: ArmControl) -> float:
    """The least motor PD stiffness (a multiple of k, for every joint) with which the energy
    certificate holds (``energy.spec_energy_certificate``), by bisection between the lowest
    stiffness of ``SPACE`` (``lag_stiffness``'s) and the highest; the lowest when it holds
    there."""
    from seadesign.design.arm.energy import spec_energy_certificate

    k = np.array([j.nominal.stiffness for j in spec.joints])
    lo, hi = SPACE["lag_stiffness"][0], SPACE["motor_stiffness"][1]
    if spec_energy_certificate(spec, lo * k).holds:
        return lo
    if not spec_energy_certificate(spec, hi * k).holds:
        return hi  # the search then reports the energy certificate as what binds
    for _ in range(STIFFNESS_BISECTIONS):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if spec_energy_certificate(spec, mid * k).holds else (mid, hi)
    return hi


#: Bisection steps on the motor stiffness floor (a factor 20 range to within 1.2 %).
STIFFNESS_BISECTIONS = 8
