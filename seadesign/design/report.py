"""The human report of a design: ``report.md`` with PNG plots (pole map, Bode plots)."""

from __future__ import annotations

import io
import math
import os
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the design modules import cvxpy: figure workers forked early must not
    from seadesign.design.pipeline import Design, JointDesign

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


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _vec(v: Any) -> str:
    return "[" + ", ".join(_fmt(float(x)) for x in np.asarray(v).reshape(-1)) + "]"


def _pole(p: complex) -> str:
    if abs(p.imag) < 1e-9 * max(abs(p), 1.0):
        return _fmt(p.real)
    return f"{_fmt(p.real)} {'+' if p.imag >= 0 else '-'} {_fmt(abs(p.imag))}j"


def _matrix(M: Any) -> list[str]:
    rows = np.atleast_2d(np.asarray(M))
    return ["    " + "  ".join(f"{float(x):12.5g}" for x in row) for row in rows]


def joint_section(jd: JointDesign) -> list[str]:
    from seadesign.design.document import assumptions
    from seadesign.design.running_report import running_section

    j, m, syn, obs, mg = jd.spec, jd.model, jd.synthesis, jd.observer, jd.margins
    n = j.nominal
    cert = syn.certificate
    lines = [
        f"## Joint `{j.name}` ({j.mode.value} control)",
        "",
        "| parameter | value |",
        "|---|---|",
        f"| J_n, b_Jn | {_fmt(n.motor_inertia)} kg m^2, {_fmt(n.motor_damping)} N m s/rad |",
        f"| k_n | {_fmt(n.stiffness)} N m/rad |",
        f"| m_n, b_mn | {_fmt(n.link_inertia)} kg m^2, {_fmt(n.link_damping)} N m s/rad |",
        "",
        "### Brunovsky form (Eqs. 13-14)",
        "",
        f"Flat output xi1 = {_fmt(m.flat_output_gain)} * qm. a_c^T = {_vec(m.a_c)}; "
        f"scaled condition numbers: controllability {_fmt(m.ctrb_condition)}, "
        f"T {_fmt(m.T_condition)}.",
        "",
        "```",
        "T =",
        *_matrix(m.T),
        "```",
        "",
        "### Disturbance observer (Eqs. 9-12)",
        "",
        f"Poles {', '.join(_pole(p) for p in obs.poles)}; gains L = {_vec(obs.L)}.",
        f"Estimation-error bounds ({'exact' if obs.bounds_exact else 'numerical L1 norm'}):"
        f" matched {_vec(jd.estimation_bounds.matched)}, mismatched "
        f"{_vec(jd.estimation_bounds.mismatched)} (N m, N m/s, N m/s^2).",
        "",
        "### State feedback (Eq. 18)",
        "",
        f"K = {_vec(syn.K)}",
        "",
        f"Closed-loop error poles: {', '.join(_pole(p) for p in syn.closed_loop_poles)} rad/s.",
        "",
        f"Certificate ({'passed' if cert.passed else 'FAILED'}; LMIs must be below "
        f"{-cert.threshold:.3g}):",
        "",
        "| check | value |",
        "|---|---|",
        f"| min eig P (scaled) | {cert.P_min_eig:.4g} |",
        f"| min eig Q of Eq. (18) (scaled) | {cert.Q_min_eig:.4g} |",
        f"| decay LMI max eig | {cert.decay_max_eig:.4g} |",
        f"| disk LMI max eig | {cert.disk_max_eig:.4g} |",
        f"| sector LMI max eig | {cert.sector_max_eig:.4g} |",
        f"| invariant-ellipsoid LMI max eig | {cert.ellipsoid_max_eig:.4g} |",
        f"| pole margins: decay / frequency / damping | {cert.pole_decay_margin:.4g} rad/s / "
        f"{cert.pole_frequency_margin:.4g} rad/s / {cert.pole_damping_margin:.4g} |",
        "",
        "### Ultimate bound",
        "",
        f"**|{jd.output_name}| <= {syn.output_bound:.4g} {jd.output_unit}** after transients "
        f"(feedback torque |K e| <= {syn.feedback_bound:.4g} N m), provided that:",
        "",
        *[f"- {a}" for a in assumptions(jd)],
        "",
        *running_section(jd),
        "### Margins of the continuous nominal loop (plant input)",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| gain margin (increase) | {mg.gain_margin_db:.4g} dB |",
        f"| gain-reduction margin | {mg.gain_reduction_margin_db:.4g} dB at "
        f"{mg.gain_reduction_frequency:.4g} rad/s |",
        f"| phase margin | {mg.phase_margin_deg:.4g} deg at {mg.gain_crossover:.4g} rad/s |",
        f"| delay margin | {mg.delay_margin * 1e3:.4g} ms |",
        f"| min abs(1 + L) | {mg.stability_margin:.4g} |",
        f"| feedback bandwidth to {mg.bandwidth_output} | {mg.bandwidth:.4g} rad/s "
        f"({mg.bandwidth / (2 * math.pi):.4g} Hz) |",
        "",
        *(["### Warnings", "", *[f"- {w}" for w in jd.warnings], ""] if jd.warnings else []),
        f"![pole map]({j.name}_poles.png)",
        f"![Bode of the loop and the closed loop]({j.name}_bode.png)",
        "",
    ]
    return lines


def markdown(d: Design) -> str:
    s = d.spec
    head = [
        f"# Design report: `{s.name}`",
        "",
        f"Spec SHA-256 `{s.sha256}`; sample time {s.sample_time:g} s; {len(s.joints)} joint(s).",
        "Method: Sariyildiz, *A Unified Robust Motion Controller Synthesis for Compliant Robots "
        "Driven by Series Elastic Actuators*: second-order DOb, Brunovsky-form state feedback, "
        "K and P of Eq. (18) from LMI regions (Chilali & Gahinet 1996) and an invariant "
        "ellipsoid.",
        "",
        "| joint | mode | K | fastest error pole | ultimate bound | phase margin | delay margin "
        "| bandwidth |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for jd in d.joints:
        mg = jd.margins
        head.append(
            f"| {jd.spec.name} | {jd.spec.mode.value} | {_vec(jd.synthesis.K)} | "
            f"{max(abs(p) for p in jd.synthesis.closed_loop_poles):.4g} rad/s | "
            f"{jd.synthesis.output_bound:.3g} {jd.output_unit} | {mg.phase_margin_deg:.3g} deg | "
            f"{mg.delay_margin * 1e3:.3g} ms | {mg.bandwidth:.4g} rad/s |"
        )
    head.append("")
    body = [line for jd in d.joints for line in joint_section(jd)]
    return "\n".join(head + body) + "\n"


_RENDER: list[JointDesign] = []
#: Figure workers yield the cores to the command's critical path (its imports, the LMI workers);
#: what they draw is only waited for at the end.
FIGURE_NICENESS = 10
#: Figures in the order they are handed to workers: the Bode plots (~0.17 s each) first.
KINDS = ("bode", "poles")


def _render(task: tuple[int, str]) -> tuple[str, bytes]:
    return _draw(_RENDER[task[0]], task[1])


def _draw(jd: Any, kind: str) -> tuple[str, bytes]:
    if kind == "poles":
        return f"{jd.spec.name}_poles.png", pole_map(jd)
    return f"{jd.spec.name}_bode.png", bode_plot(jd)


def figure_view(jd: JointDesign) -> SimpleNamespace:
    """What ``pole_map`` and ``bode_plot`` read of a joint, as plain data: it pickles without the
    design modules (which import cvxpy), for figure workers forked before them."""
    r, mg = jd.spec.design, jd.margins
    return SimpleNamespace(
        spec=SimpleNamespace(
            name=jd.spec.name,
            design=SimpleNamespace(
                decay_rate=r.decay_rate,
                min_damping=r.min_damping,
                max_natural_frequency=r.max_natural_frequency,
            ),
        ),
        synthesis=SimpleNamespace(closed_loop_poles=jd.synthesis.closed_loop_poles),
        observer=SimpleNamespace(poles=jd.observer.poles),
        loops=SimpleNamespace(closed_poles=jd.loops.closed_poles),
        bode=SimpleNamespace(w=jd.bode.w, L=jd.bode.L, T=jd.bode.T),
        margins=SimpleNamespace(
            gain_crossover=mg.gain_crossover,
            phase_margin_deg=mg.phase_margin_deg,
            bandwidth=mg.bandwidth,
            bandwidth_output=mg.bandwidth_output,
        ),
    )


def _warm_up() -> None:
    """Import pyplot and draw a throwaway figure (fonts, text layout, the PNG writer), so that
    the first real figure of a worker costs what the others do. Leaves no state that changes
    later figures' bytes (their PNGs are compared in the tests)."""
    from matplotlib.ticker import FuncFormatter

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(2.0, 1.5))
    ax.semilogx([1.0, 10.0], [0.0, 1.0], ".", label="x")
    ax.xaxis.set_major_formatter(FuncFormatter(_decade))
    ax.set_title("warm-up", fontsize=8)
    ax.legend(fontsize=8)
    _png(fig)


def _figure_worker(tasks: Any, results: Any) -> None:
    results.cancel_join_thread()  # exit at once; the parent takes only the results it needs
    os.nice(FIGURE_NICENESS)
    _warm_up()
    while (task := tasks.get()) is not None:
        key, view, kind = task
        results.put((key, _draw(view, kind)))


class FigureWorkers:
    """Figure processes forked at the start of ``synth``, before its heavy imports: each imports
    matplotlib and warms up (~0.4 s of CPU) on the core the parent's single-threaded imports leave
    free, then draws the figures put on a shared queue (plain data, ``figure_view``), whichever
    worker is free first. ``submit`` may be called as soon as a joint is designed (the LMIs of
    the others still running); ``render`` takes what was submitted for the same data and draws
    the rest (a joint adjusted afterwards has other data)."""

    def __init__(self, n: int) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self.tasks: Any = ctx.Queue()
        self.results: Any = ctx.Queue()
        self.tasks.cancel_join_thread()
        self.submitted: set[bytes] = set()
        self.done: dict[bytes, tuple[str, bytes]] = {}
        self.procs = [
            ctx.Process(target=_figure_worker, args=(self.tasks, self.results), daemon=True)
            for _ in range(n)
        ]
        for proc in self.procs:
            proc.start()

    @classmethod
    def start(cls, tasks: int = 6) -> FigureWorkers | None:
        """Workers for about ``tasks`` figures (one per core, at most one per figure), or None
        where figures are better drawn in this process (one core, no fork)."""
        import multiprocessing as mp

        from seadesign.cores import available_cores

        n = min(available_cores(), tasks)
        if n < 2 or "fork" not in mp.get_all_start_methods():
            return None
        return cls(n)

    def submit(self, jd: JointDesign) -> None:
        """Start drawing a designed joint's figures (Bode first)."""
        view = figure_view(jd)
        for kind in KINDS:
            key = _key(view, kind)
            if key not in self.submitted:
                self.submitted.add(key)
                self.tasks.put((key, view, kind))

    def render(self, jobs: list[tuple[SimpleNamespace, str]]) -> list[tuple[str, bytes]]:
        """Every (view, kind) drawn, in the order of ``jobs``."""
        keys = [_key(view, kind) for view, kind in jobs]
        for key, (view, kind) in zip(keys, jobs, strict=True):
            if key not in self.submitted:
                self.submitted.add(key)
                self.tasks.put((key, view, kind))
        while any(k not in self.done for k in keys):
            key, drawn = self.results.get()
            self.done[key] = drawn
        return [self.done[k] for k in keys]

    def close(self, wait: bool = True) -> None:
        """Stop the workers: when idle (``wait``), else at once (the command failed)."""
        if wait:
            for _ in self.procs:
                self.tasks.put(None)
        for proc in self.procs:
            if wait:
                proc.join(timeout=1.0)
            if proc.is_alive():
                proc.terminate()
                proc.join()


def _key(view: SimpleNamespace, kind: str) -> bytes:
    """Identical bytes for identical figure data (so a figure drawn early may be reused)."""
    import pickle

    return pickle.dumps((kind, view), protocol=5)


def report_files(
    d: Design, workers: int | None = None, figures: FigureWorkers | None = None
) -> dict[str, bytes]:
    """``report.md`` and its PNGs, ready to be written.

    Figures are independent, so with several cores they are rendered in other processes
    (matplotlib draws on one core; a figure costs ~0.1-0.2 s): ``figures`` (started early by
    the caller) or else a pool forked here. The bytes do not depend on where a figure was drawn.
    """
    import multiprocessing as mp

    tasks = [(i, kind) for kind in KINDS for i in range(len(d.joints))]
    if figures is not None:
        views = [figure_view(jd) for jd in d.joints]
        rendered = figures.render([(views[i], kind) for i, kind in tasks])
    else:
        from seadesign.cores import available_cores

        n = workers if workers is not None else min(available_cores(), len(tasks))
        _RENDER[:] = list(d.joints)
        try:
            if n > 1 and "fork" in mp.get_all_start_methods():
                with mp.get_context("fork").Pool(n) as pool:
                    rendered = pool.map(_render, tasks)
            else:
                rendered = [_render(t) for t in tasks]
        finally:
            _RENDER.clear()
    drawn = dict(rendered)
    files = {
        n: drawn[n] for jd in d.joints for n in (f"{jd.spec.name}_{k}.png" for k in KINDS[::-1])
    }
    files["report.md"] = markdown(d).encode()
    return files
