"""``synthesize`` and ``load_design``: a spec's design, with its certificates, as a ``Design``.

A ``Design`` is what ``seadesign synth`` writes: the document of ``design.json`` (every joint's
Eq. (7) model, the DOb of Eqs. (9)-(12), K and P of Eq. (18) with their re-checked certificate,
the sampled loop's certificate, and the arm-level law where ``robot.control`` is collocated)
and, where asked for, ``report.md`` with its figures.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from seadesign.spec.spec import Spec

if TYPE_CHECKING:  # types only: the design modules import cvxpy and CasADi
    from seadesign.design.figure_workers import FigureWorkers
    from seadesign.design.pipeline import Design as JointsDesign


@dataclass(frozen=True)
class Certificate:
    """One certificate of a design: what it is of (``name``, e.g. ``lmi[shoulder]``), whether
    it holds, and its one-line summary."""

    name: str
    holds: bool
    summary: str


@dataclass(frozen=True)
class Design:
    """A design: its ``document`` (the content of ``design.json``), its SHA-256 (of the bytes
    ``to_json`` gives, which is what ``write`` stores) and the report's files, if any.

    ``joints`` is the in-memory design (``seadesign.design.pipeline.Design``) when this design
    was synthesised here; None for one loaded from a file."""

    document: dict[str, Any]
    sha256: str
    report: dict[str, bytes] = field(default_factory=dict, repr=False)
    joints: JointsDesign | None = field(default=None, repr=False, compare=False)
    #: Where the design came from (a design.json path, or the spec's), for messages.
    source: str = field(default="", compare=False)

    @property
    def name(self) -> str:
        return str(self.document["spec"]["name"])

    @property
    def spec(self) -> Spec:
        """The spec the design is of (for an adjusted design, the adjusted spec)."""
        from seadesign.spec.spec import validate_spec

        doc = self.document
        return validate_spec(doc["spec"], self.source or "design.json", doc.get("robot_urdf"))

    @property
    def certificates(self) -> list[Certificate]:
        """Per joint its Eq. (18) certificate (``lmi[joint]``) and its sampled loop
        (``sampled[joint]``); the arm-level law's on the nominal arm (``coupled[scenario]``)
        and over the tolerance box (``coupled_box[scenario]``) where there is one."""
        return certificates_of(self.document)

    @property
    def holds(self) -> bool:
        """Whether every certificate holds (a design written as fragile does not)."""
        return all(c.holds for c in self.certificates)

    def to_json(self) -> str:
        """The text of ``design.json`` (canonical JSON: the same design gives the same bytes)."""
        from seadesign.design.document import dumps

        return dumps(self.document)

    def write(self, directory: str | Path, report: str | Path | None = None) -> list[Path]:
        """Write ``design.json`` into ``directory`` and the report's files (if the design has
        them) into ``report`` (default: the same directory), each atomically."""
        from seadesign.outputs import write_files

        out = Path(directory)
        written = write_files(out, {"design.json": self.to_json().encode()})
        if self.report:
            written += write_files(Path(report) if report is not None else out, self.report)
        return written

    def __repr__(self) -> str:
        certs = self.certificates
        held = sum(c.holds for c in certs)
        joints = len(self.document.get("joints", []))
        return (
            f"<Design {self.name!r}: {joints} joint(s), {held}/{len(certs)} certificates hold, "
            f"sha256 {self.sha256[:12]}>"
        )


def certificates_of(doc: dict[str, Any]) -> list[Certificate]:
    """The certificates a design document records (``Design.certificates``)."""
    out = []
    for j in doc.get("joints", []):
        cert = j.get("certificate") or {}
        failures = "; ".join(cert.get("failures") or []) or "every LMI re-checks"
        out.append(Certificate(f"lmi[{j['name']}]", bool(cert.get("passed")), failures))
        s = j.get("sampled_loop")
        if s is not None:
            holds = bool(s["holds"]) and not s["fragile"]
            text = f"worst spectral radius {s['worst_spectral_radius']} against {s['limit']}" + (
                " (written as fragile)" if s["fragile"] else ""
            )
            out.append(Certificate(f"sampled[{j['name']}]", holds, text))
    arm = doc.get("arm_control") or {}
    for scenario, check in (arm.get("coupled_nominal_arm") or {}).items():
        out.append(Certificate(f"coupled[{scenario}]", bool(check["stable"]), check["summary"]))
        box = check.get("box")
        if box is not None:
            out.append(Certificate(f"coupled_box[{scenario}]", bool(box["stable"]), box["summary"]))
    return out


def design_of(document: dict[str, Any]) -> Design:
    """A ``Design`` of a document (its SHA-256 of the canonical text)."""
    from seadesign.design.document import dumps

    return Design(document, hashlib.sha256(dumps(document).encode()).hexdigest())


def load_design(path: str | Path) -> Design:
    """Read a ``design.json`` (``SpecError``, exit code 2, if it is not one). Its SHA-256 is
    of the file's bytes, as ``seadesign codegen`` and ``verify`` stamp it."""
    from seadesign.embedded.codegen.load import load_design as read

    doc, sha = read(Path(path))
    return Design(doc, sha, source=str(path))


def synthesize(
    spec: Spec | str | Path,
    *,
    adjust: bool = False,
    allow_fragile: bool = False,
    report: bool = False,
) -> Design:
    """Design every joint of ``spec``: Brunovsky form, DOb gains, K and P of Eq. (18) with
    re-checked certificates, certified ultimate bounds, margins, the sampled loop's
    certificate, and the arm-level law where ``robot.control`` is collocated.

    ``adjust``: a joint whose sampled loop does not hold under the implementation assumptions
    gets the slower region and observer that hold (``JointDesign.adjustment`` says what
    changed). ``allow_fragile``: such a joint is kept and marked fragile (verify fails it).
    Otherwise it is refused: ``DesignError`` (exit code 1) with a diagnosis. ``report``: also
    draw ``report.md`` and its figures (``Design.report``).

    >>> import seadesign as sd
    >>> d = sd.synthesize("specs/bench_sea.yaml")
    >>> d.holds, [c.name for c in d.certificates]
    (True, ['lmi[joint1]', 'sampled[joint1]'])
    """
    from seadesign.errors import Problem, SpecError

    if adjust and allow_fragile:
        raise SpecError([Problem("adjust", "adjust and allow_fragile exclude each other")])
    from seadesign.spec.spec import load_spec

    s = spec if isinstance(spec, Spec) else load_spec(spec)
    policy = "adjust" if adjust else "fragile" if allow_fragile else "refuse"
    with _figure_workers(report) as figures:
        from seadesign.design.adjustment import robust_design
        from seadesign.design.pipeline import design

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if figures is None:
                d = robust_design(s, policy)
            else:  # draw each joint's figures while the others are designed and certified
                d = robust_design(s, policy, lambda sp: design(sp, on_joint=figures.submit))
        files, doc = _report_and_document(d, report, figures)
    from seadesign.design.document import dumps

    sha = hashlib.sha256(dumps(doc).encode()).hexdigest()
    return Design(doc, sha, files, d, s.source)


@contextmanager
def _figure_workers(report: bool) -> Iterator[FigureWorkers | None]:
    """The report's figure processes, forked now so that they import matplotlib while this
    process imports cvxpy and solves (``figure_workers.FigureWorkers``); stopped on the way out."""
    if not report:
        yield None
        return
    from seadesign.design.figure_workers import FigureWorkers

    figures = FigureWorkers.start()
    try:
        yield figures
    except BaseException:
        if figures is not None:
            figures.close(wait=False)
        raise
    if figures is not None:
        figures.close()


def _report_and_document(
    d: JointsDesign, report: bool, figures: FigureWorkers | None
) -> tuple[dict[str, bytes], dict[str, Any]]:
    """The report's files (report.md and its figures, if asked for) and the design document,
    both with the arm-level law and its certificate where robot.control is collocated."""
    from concurrent.futures import ThreadPoolExecutor

    from seadesign.design.document import document
    from seadesign.spec.arm_control import ArmControl

    files: dict[str, bytes] = {}
    arm = None
    # The arm-level law and its certificate, in a thread while the figures are drawn. Not
    # beside the joints' LMIs: their worker pool forks, and a fork while another thread
    # runs can leave that thread's locks held in the children.
    with ThreadPoolExecutor(max_workers=1) as pool:  # waited for, also on an error
        if ArmControl.of(d.spec.data).collocated:
            from seadesign.design.arm.record import arm_document
            from seadesign.sim.runs import Designs

            designs = Designs(d.spec)
            designs.seed(d)
            arm = pool.submit(arm_document, d.spec, designs)
        if report:
            from seadesign.design.report import report_files

            files.update(report_files(d, figures=figures))
        doc = document(d)
        if arm is not None:
            doc["arm_control"] = arm.result()
            if "report.md" in files:
                from seadesign.design.arm.record import arm_report

                lines = ["", *arm_report(doc["arm_control"])]
                files["report.md"] += "\n".join(lines).encode()
    return files, doc


def as_design(target: Design | Spec | str | Path) -> Design:
    """What ``generate_c`` and ``verify`` take: a ``Design`` as it is, a design.json path read
    (``load_design``), and a spec (or a path to one) synthesised first."""
    if isinstance(target, Design):
        return target
    if isinstance(target, Spec) or not is_design_file(Path(target)):
        return synthesize(target)
    return load_design(target)


def is_design_file(path: Path) -> bool:
    """Whether ``path`` holds a design document rather than a spec: a ``.json`` name, or
    (any other name) text that starts as a JSON object does."""
    if path.suffix.lower() == ".json":
        return True
    if path.suffix.lower() in (".yaml", ".yml"):
        return False
    try:
        with path.open("rb") as f:
            head = f.read(256).lstrip()
    except OSError:
        return False  # the spec loader names the problem
    return head.startswith(b"{")


def parsed(text: str) -> dict[str, Any]:
    """A design document from its JSON text (``Design.to_json``'s inverse)."""
    doc: dict[str, Any] = json.loads(text)
    return doc
