"""A joint's figures in the design report, as PNG bytes: the pole map over the LMI region and the
Bode plots of the loop and the closed loop (``report``); the PNG writer the other reports share."""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the design modules import cvxpy: figure workers forked early must not
    from seadesign.design.pipeline import JointDesign

#: Fixed PNG metadata so that the images depend only on the design.
PNG_METADATA: dict[str, Any] = {"Software": None}
#: Decade labels of the log frequency axes as plain text with superscripts (10⁻¹, 10², ...): it
#: reads like matplotlib's default mathtext, which costs a parser and a layout per label.
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _decade(x: float, _pos: int | None = None) -> str:
    e = math.log10(x) if x > 0 else math.nan
    if not math.isfinite(e) or abs(e - round(e)) > 1e-9:
        return ""
    return "10" + str(round(e)).translate(_SUPERSCRIPT)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata=PNG_METADATA)
    _pyplot().close(fig)
    return buf.getvalue()


def pole_map(jd: JointDesign) -> bytes:
    """Closed-loop error poles, observer poles and the full loop's poles over the LMI region."""
    plt = _pyplot()
    region = jd.spec.design
    fig, ax = plt.subplots(figsize=(6.0, 4.8))
    err = np.array(jd.synthesis.closed_loop_poles)
    obs = np.array(jd.observer.poles)
    full = np.array(jd.loops.closed_poles)
    extent = 1.15 * max(region.max_natural_frequency, float(np.max(np.abs(obs))))
    xs = np.linspace(-extent, 0.05 * extent, 240)
    ys = np.linspace(-extent, extent, 240)
    X, Y = np.meshgrid(xs, ys)
    S = X + 1j * Y
    theta = math.acos(region.min_damping)
    inside = (
        (-region.decay_rate >= X)
        & (np.abs(S) <= region.max_natural_frequency)
        & (np.abs(Y) <= -X * math.tan(theta))
    )
    ax.contourf(X, Y, inside.astype(float), levels=[0.5, 1.5], colors=["#d9ead3"])
    ax.contour(X, Y, inside.astype(float), levels=[0.5], colors=["#6aa84f"], linewidths=1.0)
    ax.plot(full.real, full.imag, ".", color="0.6", label="full nominal loop")
    ax.plot(obs.real, obs.imag, "o", mfc="none", color="tab:blue", label="observer (each channel)")
    ax.plot(err.real, err.imag, "x", color="tab:red", ms=8, label="error dynamics (K)")
    ax.axhline(0, color="0.8", lw=0.8)
    ax.axvline(0, color="0.8", lw=0.8)
    ax.set_xlim(-extent, 0.05 * extent)
    ax.set_ylim(-extent, extent)
    ax.set_xlabel("Re s [rad/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.set_title(
        f"{jd.spec.name}: region Re<=-{region.decay_rate:g}, zeta>={region.min_damping:g}, "
        f"|s|<={region.max_natural_frequency:g}",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    ax.set_aspect("equal")
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.1, top=0.93)
    return _png(fig)


def _bode_column(axes: Any, w: Any, H: Any, title: str, mark: tuple[float, str]) -> None:
    from matplotlib.ticker import FuncFormatter

    a1, a2 = axes
    a1.semilogx(w, 20 * np.log10(np.abs(H)))
    a1.set_ylabel("|H| [dB]")
    a2.semilogx(w, np.degrees(np.unwrap(np.angle(H))))
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [rad/s]")
    for a in (a1, a2):
        a.minorticks_off()  # minor ticks of log axes cost hundreds of artists each
        a.xaxis.set_major_formatter(FuncFormatter(_decade))
        a.grid(True, alpha=0.3)
        if math.isfinite(mark[0]):
            a.axvline(mark[0], color="tab:red", lw=0.8, ls="--")
    a1.set_title(f"{title}\n{mark[1]}", fontsize=8)


def bode_plot(jd: JointDesign) -> bytes:
    """Bode of the loop at the plant input (left) and of the closed loop (right)."""
    plt = _pyplot()
    data = jd.bode
    mg = jd.margins
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 5.6), sharex=True)
    _bode_column(
        axes[:, 0],
        data.w,
        data.L,
        "loop at the plant input L = -C P",
        (mg.gain_crossover, f"PM {mg.phase_margin_deg:.3g} deg at {mg.gain_crossover:.4g} rad/s"),
    )
    _bode_column(
        axes[:, 1],
        data.w,
        data.T,
        f"reference -> {mg.bandwidth_output} (derivatives not fed forward)",
        (mg.bandwidth, f"-3 dB at {mg.bandwidth:.4g} rad/s"),
    )
    fig.suptitle(f"{jd.spec.name}", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.09, top=0.86, wspace=0.25, hspace=0.12)
    return _png(fig)
