"""rerun recordings of closed-loop runs (one ``.rrd`` file per run).

Entities (``J`` = joint name; time line ``time``, integer nanoseconds since the start, since a
float-seconds column is truncated to ns and lands 1 ns early for ~1 % of samples):

* ``joints/J/controlled/{reference, measured, actual}``: link angle (rad) or spring torque (N m)
* ``joints/J/error``, ``joints/J/motor_torque``
* ``joints/J/demand/{reference, limit}``: the motor torque exact tracking of the reference needs
  on this plant (``sim.demand``; position joints of an arm) and the joint's torque limit (N m)
* ``joints/J/disturbance/{matched, matched_estimate, mismatched, mismatched_estimate}`` (N m)
* ``joints/J/disturbance_rate/{matched, mismatched}_estimate_d1`` and ``..._d2`` (the DOb's
  derivative estimates, N m/s and N m/s^2)
* ``joints/J/internals/NAME``: the controller's internal signals, if it shows any
  (``results.internals``: an outer loop's torque reference, a set point, a load estimate)
* ``arm`` (``LineStrips2D``, the links in the plane), ``tip_force`` (``Arrows2D``), ``ball``.

Time series are sent in bulk with ``send_columns`` (per-sample logging is ~350x slower); the arm
is logged at ``ARM_RATE`` frames per second.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from seadesign.results import SimulationResult

#: Frames per second of the 2D arm view (the viewer interpolates nothing: 100 fps is smooth).
ARM_RATE = 100.0
#: Scale of the contact-force arrow, m per N.
FORCE_ARROW_SCALE = 0.002


def write_rrd(result: SimulationResult, path: Path) -> None:
    """Write one run to ``path`` (a new recording; the file is replaced)."""
    import rerun as rr

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream(f"seadesign_{result.scenario}_{result.controller}")
    rec.set_sinks(rr.FileSink(str(tmp)))
    ns = np.round(result.t * 1e9).astype(np.int64).astype("timedelta64[ns]")
    index = [rr.TimeColumn("time", duration=ns)]

    def series(entity: str, values: np.ndarray, name: str) -> None:
        rec.log(entity, rr.SeriesLines(names=name), static=True)
        rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))

    for i, joint in enumerate(result.joint_names):
        base = f"joints/{joint}"
        series(f"{base}/controlled/reference", result.reference[:, i], "reference")
        series(f"{base}/controlled/measured", result.measured_controlled[:, i], "measured")
        series(f"{base}/controlled/actual", result.controlled[:, i], "actual")
        series(f"{base}/error", result.error[:, i], "error")
        series(f"{base}/motor_torque", result.motor_torque[:, i], "motor torque")
        if result.demand is not None and np.isfinite(result.demand[:, i]).all():
            series(f"{base}/demand/reference", result.demand[:, i], "reference's demand")
            limit = math.inf if result.torque_limit is None else float(result.torque_limit[i])
            if math.isfinite(limit):
                series(f"{base}/demand/limit", np.full(result.t.size, limit), "torque limit")
        series(f"{base}/disturbance/matched", result.disturbance[:, 2 * i], "matched (true)")
        series(
            f"{base}/disturbance/mismatched", result.disturbance[:, 2 * i + 1], "mismatched (true)"
        )
        if result.estimate is not None:
            est = result.estimate[:, 6 * i : 6 * i + 6]
            series(f"{base}/disturbance/matched_estimate", est[:, 0], "matched (estimate)")
            series(f"{base}/disturbance/mismatched_estimate", est[:, 3], "mismatched (estimate)")
            for k, suffix in ((1, "d1"), (2, "d2")):
                series(
                    f"{base}/disturbance_rate/matched_estimate_{suffix}",
                    est[:, k],
                    f"matched {suffix}",
                )
                series(
                    f"{base}/disturbance_rate/mismatched_estimate_{suffix}",
                    est[:, 3 + k],
                    f"mismatched {suffix}",
                )
        for name, values in result.internals.items():
            series(f"{base}/internals/{name}", values[:, i], name)
    dt = float(result.t[1] - result.t[0]) if result.t.size > 1 else 1.0
    every = max(1, round(1.0 / (ARM_RATE * dt)))
    for k in range(0, result.t.size, every):
        rec.set_time("time", duration=ns[k])
        rec.log("arm", rr.LineStrips2D([result.points[k]], radii=0.008))
        f = result.contact_force[k]
        if np.any(f != 0.0):
            rec.log(
                "tip_force",
                rr.Arrows2D(origins=[result.points[k, -1]], vectors=[f * FORCE_ARROW_SCALE]),
            )
    if result.ball is not None:
        x, y, radius = result.ball
        angles = np.linspace(0.0, 2.0 * math.pi, 73)
        circle = np.stack([x + radius * np.cos(angles), y + radius * np.sin(angles)], axis=1)
        rec.log("ball", rr.LineStrips2D([circle]), static=True)
    rec.flush()
    rec.disconnect()
    tmp.replace(path)


def read_scalars(path: Path) -> dict[str, np.ndarray]:
    """Scalar time series of a recording by entity path (for tests and tools)."""
    from rerun.chunk import RrdReader

    out: dict[str, list[np.ndarray]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        col = batch.column("Scalars:scalars").to_pylist()
        values = np.array([v[0] if isinstance(v, list) else v for v in col], dtype=float)
        out.setdefault(str(chunk.entity_path), []).append(values)
    return {k: np.concatenate(v) for k, v in out.items()}
