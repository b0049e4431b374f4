"""The design report's figures drawn in other processes: ``FigureWorkers`` forked at the start of
``synth`` (before its heavy imports) or a pool forked when the report is written
(``drawn_figures``); what they draw is plain data (``figure_view``), the bytes the same as drawn
here."""

from __future__ import annotations

import os
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from seadesign.design.figures import _decade, _png, _pyplot, bode_plot, pole_map

if TYPE_CHECKING:  # the design modules import cvxpy: figure workers forked early must not
    from seadesign.design.pipeline import Design, JointDesign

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


def drawn_figures(
    d: Design, workers: int | None = None, figures: FigureWorkers | None = None
) -> dict[str, bytes]:
    """Every figure of the design's joints, by file name (``report_files``): drawn by
    ``figures`` (started early by the caller) or else by a pool of ``workers`` processes forked
    here (default: one per core, at most one per figure; one: drawn in this process)."""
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
    return dict(rendered)
