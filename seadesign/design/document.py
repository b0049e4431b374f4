"""``design.json``: the machine-readable, self-contained record of a design.

The document carries its format version, the validated spec and its SHA-256, the tool and
dependency versions, and per joint every matrix of the design with its certificate. It is
canonical JSON (sorted keys, shortest round-trip floats), so the same spec gives the same bytes.
Non-finite numbers are written as the strings ``"inf"`` and ``"-inf"`` (``null`` for undefined).
"""

from __future__ import annotations

import math
import platform
from importlib import metadata
from typing import Any

import numpy as np

from seadesign.design.pipeline import Design, JointDesign
from seadesign.spec.spec import Mode

DESIGN_FORMAT_VERSION = 1

#: Packages whose versions are recorded (they determine the numbers in the document).
RECORDED_PACKAGES = ("seadesign", "numpy", "scipy", "casadi", "cvxpy", "clarabel", "control")


def _num(x: float) -> Any:
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _arr(a: Any) -> Any:
    arr = np.asarray(a)
    if np.iscomplexobj(arr):
        return [[_num(z.real), _num(z.imag)] for z in arr.reshape(-1)]
    if arr.ndim == 0:
        return _num(float(arr))
    return [_arr(v) for v in arr] if arr.ndim > 1 else [_num(v) for v in arr]


def _poles(ps: Any) -> list[list[Any]]:
    return [[_num(complex(p).real), _num(complex(p).imag)] for p in ps]


def assumptions(jd: JointDesign) -> list[str]:
    """What the ultimate bound rests on, written next to it."""
    b = jd.spec.disturbance_bounds
    out = [
        "Nominal model of Eq. (7) with every model error, friction, coupling and external torque "
        "lumped into the matched and mismatched disturbances (Eqs. 3-6).",
        f"|d^3/dt^3 tau_mtc| <= {b.matched:g} N m/s^3 and |d^3/dt^3 tau_mmtc| <= "
        f"{b.mismatched:g} N m/s^3 at all times (Coulomb friction, backlash, impacts and "
        "saturation have unbounded derivatives and break this).",
        "Continuous-time controller with exact measurements of qJ, qJ', qm, qm': sampling, "
        "quantisation, noise and velocity estimation are not covered by this bound (the "
        "sampled loop's stability under the implementation assumptions is certified apart: "
        "sampled_loop).",
        "No torque saturation.",
        "Holds after transients: the observer error decays from its initial value and the "
        "tracking error enters the invariant ellipsoid {e : e^T P e <= 1} at exponential rate "
        f"a/2 = {jd.synthesis.multiplier / 2:.4g} 1/s or faster.",
    ]
    if jd.spec.mode is Mode.POSITION:
        out.append(
            "The reference q_ref is smooth and its first four derivatives are supplied exactly."
        )
    else:
        out.append(
            "tau_ref is smooth and its first two derivatives are supplied exactly; contact "
            "forces are part of the mismatched disturbance, so their third derivative must obey "
            "the bound (no impacts)."
        )
    return out


def discrete_document(jd: JointDesign, sample_time: float) -> dict[str, Any]:
    """The discrete controller's fixed matrices (controller.DiscreteJoint) at the spec's period:
    what the exported C code embeds."""
    from seadesign.design.pipeline import discretise

    dj = discretise(jd, sample_time, jd.spec.torque_limit)
    return {
        "sample_time": sample_time,
        "torque_limit": _num(dj.torque_limit),
        **{k: _arr(getattr(dj, k)) for k in DISCRETE_FIELDS},
    }


DISCRETE_FIELDS = (
    "Phi",
    "G0",
    "G1",
    "Gu",
    "Lx",
    "Phi_g",
    "Gg0",
    "Gg1",
    "Fx",
    "Fr",
    "Fg",
    "Fd",
    "init_d",
    "init_g",
    "torque_scale",
)


def model_document(jd: JointDesign) -> dict[str, Any]:
    """The joint model of Eq. (7) and its Brunovsky form (Eqs. 13-14)."""
    m = jd.model
    return {
        "A": _arr(m.A),
        "b": _arr(m.b),
        "controllability": _arr(m.ctrb),
        "T": _arr(m.T),
        "T_inv": _arr(m.T_inv),
        "Lambda": _arr(m.Lambda),
        "beta": _arr(m.beta),
        "a_c": _arr(m.a_c),
        "Gamma_map": _arr(m.G),
        "conditioning": {
            "scale_frequency": _num(m.scale_frequency),
            "controllability_scaled": _num(m.ctrb_condition),
            "T_scaled": _num(m.T_condition),
        },
    }


def observer_document(jd: JointDesign) -> dict[str, Any]:
    """The disturbance observer (Eqs. 9-12) and its estimation-error bounds."""
    obs, om = jd.observer, jd.observer_matrices
    return {
        "observer_gains": _arr(obs.L),
        "observer_poles": _poles(obs.poles),
        "observer": {
            "Ao": _arr(obs.Ao),
            "Bf": _arr(obs.Bf),
            "Bv": _arr(obs.Bv),
            "Az": _arr(om.Az),
            "Bzx": _arr(om.Bzx),
            "Bzu": _arr(om.Bzu),
            "Lx": _arr(om.Lx),
            "error_gains": _arr(obs.error_gains),
            "error_gains_exact": obs.bounds_exact,
        },
        "estimation_error_bounds": {
            "matched": _arr(jd.estimation_bounds.matched),
            "mismatched": _arr(jd.estimation_bounds.mismatched),
            "units": ["N m", "N m/s", "N m/s^2"],
        },
    }


def certificate_document(jd: JointDesign) -> dict[str, Any]:
    """The independent re-check of the synthesis (``certificate.recheck``)."""
    cert = jd.synthesis.certificate
    return {
        "passed": cert.passed,
        "failures": list(cert.failures),
        "threshold": _num(cert.threshold),
        "P_min_eig_scaled": _num(cert.P_min_eig),
        "Q_min_eig_scaled": _num(cert.Q_min_eig),
        "decay_lmi_max_eig": _num(cert.decay_max_eig),
        "disk_lmi_max_eig": _num(cert.disk_max_eig),
        "sector_lmi_max_eig": _num(cert.sector_max_eig),
        "ellipsoid_lmi_max_eig": _num(cert.ellipsoid_max_eig),
        "pole_decay_margin": _num(cert.pole_decay_margin),
        "pole_frequency_margin": _num(cert.pole_frequency_margin),
        "pole_damping_margin": _num(cert.pole_damping_margin),
        "pole_coordinate_agreement": _num(cert.poles_agree),
    }


def bound_document(jd: JointDesign) -> dict[str, Any]:
    """The ultimate bound on the controlled output and what it rests on."""
    syn = jd.synthesis
    return {
        "output": jd.output_name,
        "unit": jd.output_unit,
        "value": _num(syn.output_bound),
        "output_row": _arr(syn.output),
        "brunovsky_error_bounds": _arr(syn.component_bounds),
        "feedback_torque_bound": _num(syn.feedback_bound),
        "error_input_map": _arr(jd.error_map),
        "multiplier_a": _num(syn.multiplier),
        "multipliers_mu": _arr(syn.multipliers),
        "assumptions": assumptions(jd),
    }


def margins_document(jd: JointDesign) -> dict[str, Any]:
    """The margins of the continuous nominal loop (``analysis``)."""
    mg = jd.margins
    return {
        "gain_margin_db": _num(mg.gain_margin_db),
        "gain_margin_frequency": _num(mg.gain_margin_frequency),
        "gain_reduction_margin_db": _num(mg.gain_reduction_margin_db),
        "gain_reduction_frequency": _num(mg.gain_reduction_frequency),
        "phase_margin_deg": _num(mg.phase_margin_deg),
        "gain_crossover": _num(mg.gain_crossover),
        "delay_margin": _num(mg.delay_margin),
        "stability_margin": _num(mg.stability_margin),
        "bandwidth": _num(mg.bandwidth),
        "bandwidth_output": mg.bandwidth_output,
        "analysis_closed_loop_poles": _poles(jd.loops.closed_poles),
    }


def joint_document(jd: JointDesign) -> dict[str, Any]:
    """One joint's part of ``design.json``: every matrix of its design with its certificates."""
    syn, law = jd.synthesis, jd.law
    return {
        "name": jd.spec.name,
        "mode": jd.spec.mode.value,
        **model_document(jd),
        **observer_document(jd),
        "K": _arr(syn.K),
        "P": _arr(syn.P),
        "Q": _arr(syn.Q),
        "X": _arr(syn.X),
        "closed_loop_poles": _poles(syn.closed_loop_poles),
        "certificate": certificate_document(jd),
        "ultimate_bound": bound_document(jd),
        "control_law": {
            "Fx": _arr(law.Fx),
            "Fr": _arr(law.Fr),
            "Fg": _arr(law.Fg),
            "Fd": _arr(law.Fd),
            "Ag": _arr(law.Ag),
            "Bgr": _arr(law.Bgr),
            "Bgd": _arr(law.Bgd),
        },
        "margins": margins_document(jd),
        "solver": {"solves": syn.solves, "statuses": list(syn.solver_status)},
        "warnings": list(jd.warnings),
        "implementation": jd.spec.implementation.as_dict(),
        "sampled_loop": sampled_document(jd),
        "torque_limit_certificate": torque_document(jd),
    }


def torque_document(jd: JointDesign) -> dict[str, Any]:
    """Where the feedback torque stays within the limit (``seadesign.design.saturation``)."""
    from seadesign.design.saturation import torque_limit_certificate

    syn = jd.synthesis
    c = torque_limit_certificate(
        syn.K, syn.P, syn.X, jd.model.flat_output_gain, syn.output, jd.spec.torque_limit
    )
    return {
        "torque_limit": _num(c.torque_limit),
        "invariant_set_torque": _num(c.invariant_set_torque),
        "covers": c.covers,
        "lyapunov_level": _num(c.level),
        "max_initial_angle_error": _num(c.max_angle_error),
        "max_initial_velocity_error": _num(c.max_velocity_error),
        "max_initial_output_error": _num(c.max_output_error),
        "output_unit": jd.output_unit,
        "note": "feedback share K e only; feedforward torque comes on top",
    }


def sampled_document(jd: JointDesign) -> dict[str, Any] | None:
    """The sampled-loop certificate (``seadesign.design.sampled_certificate``), if certified."""
    c = jd.sampled
    if c is None:
        return None
    p = c.worst_parameters
    return {
        "holds": c.holds,
        "fragile": jd.fragile,
        "adjustment": jd.adjustment,
        "worst_spectral_radius": _num(c.worst_radius),
        "limit": _num(c.limit),
        "min_decay_rate": _num(c.min_decay_rate),
        "worst_decay_rate": _num(c.worst_decay_rate),
        "worst_delay": _num(c.worst_delay),
        "worst_parameters": {k: _num(getattr(p, k)) for k in p.NAMES},
        "max_delay": _num(c.max_delay),
        "nominal_zero_delay_radius": _num(c.nominal_zero_delay_radius),
        "delay_margin": _num(c.delay_margin),
        "force_tracking_bandwidth_hz": _num(jd.force_bandwidth),
        "torque_noise_rms": _num(jd.torque_noise),
    }


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in RECORDED_PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def document(d: Design) -> dict[str, Any]:
    return {
        "design_format": DESIGN_FORMAT_VERSION,
        "spec": d.spec.data,
        "spec_sha256": d.spec.sha256,
        **({"robot_urdf": d.spec.urdf.text} if d.spec.urdf is not None else {}),
        "versions": versions(),
        "sample_time": d.spec.sample_time,
        "joints": [
            {**joint_document(j), "discrete": discrete_document(j, d.spec.sample_time)}
            for j in d.joints
        ],
    }


def dumps(doc: dict[str, Any]) -> str:
    """Canonical, human-diffable JSON (sorted keys, indented, newline at the end)."""
    import json

    return json.dumps(doc, sort_keys=True, indent=1, allow_nan=False) + "\n"
