"""A batch member's result from the packed state: its figures and energy, its per-tick table if asked for."""

from __future__ import annotations

import math

import numpy as np

from smalab.backend import batch_slots as slots
from smalab.backend import metrics
from smalab.backend.batch_members import MemberResult
from smalab.backend.batch_state import PackedBatch
from smalab.backend.headless import as_the_loop_reads
from smalab.backend.runtable import RunTable
from smalab.sim.rig import counts_from_strain, encoder_counts, initial_state, wire_strains


def member_result(batch: PackedBatch, b: int) -> MemberResult:
    """Member b's result, once it has run to its end."""
    m = batch.members[b]
    ticks = int(batch.mi[b, slots.I_TICK])
    dt = m.setup.rig.tick_s
    if batch.mi[b, slots.I_STATUS] == slots.STATUS_PREHEAT_TIMEOUT:
        error = f"preheat did not reach the first value within {m.setup.preheat_max_s:g} s"
        return MemberResult((), (), error, None, ticks, ticks * dt)
    rig = m.setup.rig
    energy = tuple(
        float(batch.wi[b, w, slots.WI_ON_TICKS]) * rig.current_A**2 * rig.thermal.R_ohm * dt
        for w in range(rig.n_wires)
    )
    table = _table(batch, b) if batch.tables else None
    if table is not None:
        return MemberResult(table.metrics(m.refs), energy, None, table, ticks, ticks * dt)
    out: list[metrics.Metrics] = []
    for w, r in enumerate(m.refs):
        wf, wi = batch.wf[b, w], batch.wi[b, w]
        if r is None:
            out.append(metrics.held_off(np.array([wf[slots.WF_MAX_T]]), np.array([wf[slots.WF_MAX_T]])))
            continue
        count = wf[slots.WF_COUNT]
        max_T = wf[slots.WF_MAX_T]

        def rms(total: float, count: float = count) -> float:
            return math.sqrt(total / count) if count > 0 else math.nan

        out.append(
            metrics.Metrics(
                kind=r.kind,
                rms_temperature_error_C=rms(wf[slots.WF_SUM_MEAS]),
                rms_temperature_error_true_C=rms(wf[slots.WF_SUM_TRUE]),
                rms_strain_error=rms(wf[slots.WF_SUM_STRAIN]),
                max_temperature_C=float(max_T) if math.isfinite(max_T) else math.nan,
                counted_s=float(count * dt),
                steps_reached=int(wi[slots.WI_REACHED_STEPS]) if r.kind == "steps" else None,
                steps_total=len(r.t_s) if r.kind == "steps" else None,
            )
        )
    return MemberResult(tuple(out), energy, None, None, ticks, ticks * dt)


def _table(batch: PackedBatch, b: int) -> RunTable:
    m = batch.members[b]
    rig = m.setup.rig
    parts = batch.table_parts[b]
    T_true = np.concatenate([p[0] for p in parts])
    reading = np.concatenate([p[1] for p in parts])
    switch = np.concatenate([p[2] for p in parts]).astype(np.bool_)
    start = initial_state(rig)
    n = len(switch)
    return RunTable.build(
        t_s=np.arange(n, dtype=np.float64) * rig.tick_s,
        start_s=float(batch.mf[b, slots.F_START_S]),
        refs=m.refs,
        switch=switch,
        T_meas_C=as_the_loop_reads(reading, start.reading_C, rig),
        T_true_C=as_the_loop_reads(T_true, start.T_C, rig),
        encoder_counts=as_the_loop_reads(
            counts_from_strain(wire_strains(T_true, start, rig)[0], rig),
            encoder_counts(start.T_C, rig),
            rig,
        ),
        period_ticks=int(batch.mi[b, slots.I_PERIOD_TICKS]),
        rig=rig,
        model_wire=m.setup.model_wire,
    )
