"""Checks on the design's own numbers: the certificate (``certificate[j]``), the law and its
discretisation (``law[j]``), and the certified ultimate bound where its assumptions hold
(``bound[j]``). Each recomputes from the stored numbers, so an edit fails the check it breaks."""

from __future__ import annotations

from typing import Any

import numpy as np

from seadesign.design.discretisation import foh_discretise
from seadesign.design.saturation import torque_limit_certificate
from seadesign.spec.spec import DesignRegion, Spec
from seadesign.verification.check import Check, Session, relative_error

#: Stored matrices vs their recomputation from the stored inputs (float64 round-off of expm and
#: of a few products: ~1e-13 relative measured).
CONSISTENCY_RTOL = 1e-9

#: Stored poles vs eig(Lambda - beta K), relative to the disk radius.
POLE_RTOL = 1e-6


def check_certificate(doc: dict[str, Any], i: int, spec: Spec) -> Check:
    from seadesign.design.certificate import recheck

    j = doc["joints"][i]
    region: DesignRegion = spec.joints[i].design
    Lam, beta = np.array(j["Lambda"]), np.array(j["beta"])
    K, X = np.array(j["K"]), np.array(j["X"])
    D = np.array(j["ultimate_bound"]["error_input_map"])
    mu = np.array(j["ultimate_bound"]["multipliers_mu"])
    cert, _, _, poles = recheck(Lam, beta, K, X, D, mu, region)
    stored = np.array([complex(a, b) for a, b in j["closed_loop_poles"]])
    pole_err = float(np.max(np.abs(np.sort_complex(stored) - np.sort_complex(np.array(poles)))))
    pole_err /= region.max_natural_frequency
    P, Q = np.array(j["P"]), np.array(j["Q"])
    Acl = Lam - np.outer(beta, K)
    s = np.sqrt(np.abs(np.diag(Q)))  # Jacobi-scaled residual of Eq. (18)
    eq18 = float(np.max(np.abs((Acl.T @ P + P @ Acl + Q) / np.outer(s, s))))
    failures = list(cert.failures)
    if pole_err > POLE_RTOL:
        failures.append(
            f"stored closed-loop poles differ from eig(Lambda - beta K) by {pole_err:.3g}"
        )
    if not eq18 <= CONSISTENCY_RTOL:
        failures.append(f"Eq. (18) residual with the stored P, Q is {eq18:.3g}")
    limit = spec.joints[i].torque_limit
    tc = torque_limit_certificate(K, P, X, 1.0, np.array(j["ultimate_bound"]["output_row"]), limit)
    if not tc.covers:
        failures.append(
            f"the ultimate-bound ellipsoid needs up to {tc.invariant_set_torque:.4g} N m of "
            f"feedback torque, above the torque limit {limit:g} N m"
        )
    worst = max(cert.decay_max_eig, cert.disk_max_eig, cert.sector_max_eig, cert.ellipsoid_max_eig)
    return Check(
        f"certificate[{j['name']}]",
        not failures,
        worst,
        -cert.threshold,
        "; ".join(failures)
        or "LMIs, P > 0, Q > 0, poles in the region, Eq. (18)"
        + (
            f", feedback torque <= {tc.invariant_set_torque:.3g} N m in the invariant set "
            f"(limit {limit:g})"
            if np.isfinite(limit)
            else ""
        ),
    )


def check_bound(session: Session, i: int) -> Check:
    """The method's certified bound where its assumptions hold: the continuous nominal loop of
    the spec's joint with disturbances at the spec's third-derivative bounds."""
    from seadesign.design.boundcheck import bound_holds

    spec = session.spec
    jd = session.designs.for_modes(tuple(j.mode for j in spec.joints)).joints[i]
    ok, worst, bound = bound_holds(jd)
    return Check(
        f"bound[{jd.spec.name}]",
        ok,
        worst,
        bound,
        f"continuous nominal loop, disturbances at the bounds: peak |{jd.output_name}| "
        f"{worst:.3g} {jd.output_unit} vs certified {bound:.3g}",
    )


def check_law(doc: dict[str, Any], i: int, sample_time: float) -> Check:
    j = doc["joints"][i]
    law, obs, dd = j["control_law"], j["observer"], j["discrete"]
    K, T = np.array(j["K"]), np.array(j["T"])
    errs = {"Fx = -K T": relative_error(law["Fx"], -K @ T)}
    Az, Bzx, Bzu = np.array(obs["Az"]), np.array(obs["Bzx"]), np.array(obs["Bzu"])
    L = np.array(j["observer_gains"])
    Ao = np.array([[-L[0], 1.0, 0.0], [-L[1], 0.0, 1.0], [-L[2], 0.0, 0.0]])
    errs["observer Az from its gains"] = relative_error(
        Az, np.block([[Ao, np.zeros((3, 3))], [np.zeros((3, 3)), Ao]])
    )
    Phi, G0, G1, Gu = foh_discretise(Az, Bzx, sample_time, Bzu[:, None])
    for name, mine in (("Phi", Phi), ("G0", G0), ("G1", G1), ("Gu", Gu[:, 0])):
        errs[f"discrete {name}"] = relative_error(dd[name], mine)
    for name in ("Fx", "Fr", "Fd"):
        errs[f"discrete {name} = law {name}"] = relative_error(dd[name], law[name])
    worst_name = max(errs, key=lambda k: errs[k])
    worst = errs[worst_name]
    return Check(
        f"law[{j['name']}]",
        worst <= CONSISTENCY_RTOL,
        worst,
        CONSISTENCY_RTOL,
        f"worst: {worst_name}",
    )
