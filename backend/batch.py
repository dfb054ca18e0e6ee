"""The batch simulator: many independent headless runs in one compiled pass.

Each member of a batch is a whole headless run (`backend.headless.run`): its
own rig (plant variations), what its controller believes of the rig, its
controllers and gains, its trajectories, its seed, its period, with or
without the preheat. This module packs them into flat arrays, draws their
noise and builds their results; a compiled loop (`backend.batch_loop`,
numba) runs every member's periods and ticks: the program
(`control.program.RunProgram`), the controllers (`control.batch`, the same
arithmetic as `paper_step` / `model_step`), the plant (`sim.batch`, the same
as `sim.rig.advance`) and the paper's figures (`backend.metrics`)
accumulated row by row, so that memory stays one state per run; per-tick
tables only when asked for.

A batch of one gives the headless run's per-tick table and figures to
rounding (tests/unit/test_batch.py pins 1e-9): the noise is the same stream
(`numpy.random.default_rng(seed)`, one normal per RTD conversion and wire),
drawn here in chunks of periods between calls of the compiled loop.

Pure: no clock, no I/O; time is the tick count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from smalab.backend import batch_slots as slots
from smalab.backend import metrics
from smalab.backend.batch_loop import run_group
from smalab.backend.control import batch as cb
from smalab.backend.control.controllers import ControllerName, PlantKnowledge
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import WireGains
from smalab.backend.control.schedule import period_ticks
from smalab.backend.headless import RunSetup, as_the_loop_reads
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import Sampled
from smalab.sim import batch as sb
from smalab.sim import hysteresis, thermal
from smalab.sim.params import RigParams, WireParams
from smalab.sim.rig import (
    PlantState,
    check_load,
    counts_from_strain,
    encoder_counts,
    equilibrium_strain,
    initial_state,
    window_ticks,
    wire_strains,
)

Array = NDArray[np.float64]

GROUPS_PER_THREAD = 8  # run_batch's work split: more groups than threads balance their load


@dataclass(frozen=True)
class Member:
    """One run of a batch: what `headless.run(refs, setup, controllers)` takes, and the gains.

    paper_gains / model_gains apply to every wire (None: the defaults); wire_gains,
    one per wire, override them wire by wire (as `headless.run` takes them)."""

    refs: tuple[Sampled | None, ...]
    setup: RunSetup = field(default_factory=RunSetup)
    controllers: tuple[ControllerName, ...] = ()
    paper_gains: PaperGains | None = None
    model_gains: ModelGains | None = None
    wire_gains: tuple[WireGains | None, ...] = ()


@dataclass(frozen=True)
class MemberResult:
    metrics: tuple[metrics.Metrics, ...]  # per wire, as headless.run's
    energy_J: tuple[float, ...]  # per wire: I^2 R over the ticks switched on, preheat included, J
    error: str | None  # why the run stopped short (a preheat that timed out); metrics empty then
    table: RunTable | None  # per tick, only when asked for
    ticks: int
    duration_s: float  # the run's rig time, preheat included, s


def _check_member(m: Member) -> None:
    rig = m.setup.rig
    if len(m.refs) != rig.n_wires:
        raise ValueError(f"{len(m.refs)} trajectories for {rig.n_wires} wires")
    if not any(r is not None for r in m.refs):
        raise ValueError("every wire is held off: a run needs at least one trajectory")
    for r in m.refs:
        if r is not None and r.open_loop_width_ms is not None:
            raise ValueError("the batch simulator runs closed-loop trajectories; run open-loop ones headless")
    if m.controllers and len(m.controllers) != len(m.refs):
        raise ValueError(f"{len(m.controllers)} controllers for {len(m.refs)} wires")
    for c in m.controllers or (m.setup.controller,):
        if c not in ("paper", "model"):
            raise ValueError(f"unknown controller {c!r}; choose paper or model")
    check_load(rig.load, rig.true_wire)


@dataclass(frozen=True)
class _RigArrays:
    """What a rig packs into: computed once per distinct rig of a batch, not per member."""

    plant: Array
    heat: Array
    true_wire: Array
    load: Array
    enc: Array
    start: PlantState
    counts0: float  # the encoder's count at the start, as the headless run's row 0 reads it
    eps0: float  # the true wire's strain at the start


@lru_cache(maxsize=64)
def _rig_arrays(rig: RigParams) -> _RigArrays:
    start = initial_state(rig)
    return _RigArrays(
        plant=sb.plant_vector(rig),
        heat=sb.heating_table(rig),
        true_wire=sb.wire_vector(rig.true_wire),
        load=sb.load_vector(rig.load),
        enc=sb.encoder_vector(rig.encoder),
        start=start,
        counts0=float(encoder_counts(start.T_C, rig)[0]),
        eps0=float(equilibrium_strain(start.T_C, rig.load, rig.true_wire)[0]),
    )


@lru_cache(maxsize=64)
def _wire_vector(wire: WireParams) -> Array:
    return sb.wire_vector(wire)


@lru_cache(maxsize=64)
def _knowledge_arrays(know: PlantKnowledge) -> tuple[Array, Array, Array]:
    """What the controllers know of the plant (the K_* slots) and the model's rise table."""
    th = know.thermal
    vector = np.array(
        [
            know.ambient_C,
            know.current_A,
            know.current_A**2,
            know.period_ms,
            know.sensor_lag_s,
            th.a2_per_s,
            th.R_ohm,
            th.a1_c1,
            th.a1_k1_per_A2,
            th.a1_c2,
            th.a1_k2_per_A2,
            know.eq13.slope_A2_per_C,
            know.eq13.intercept_A2,
        ]
    )
    assert len(vector) == cb.K_SLOTS
    rise_x, rise_C = thermal.rise_table(th, know.current_A**2)
    return vector, rise_x, rise_C


class _Batch:
    """The packed arrays of a batch and its noise generators."""

    def __init__(self, members: Sequence[Member], tables: bool, chunk_periods: int) -> None:
        for m in members:
            _check_member(m)
        self.members = list(members)
        B = len(members)
        W = max(m.setup.rig.n_wires for m in members)
        L = max(len(r.t_s) for m in members for r in m.refs if r is not None)
        win_max = max(window_ticks(m.setup.rig) for m in members)
        self.B, self.W = B, W
        self.mi = np.zeros((B, slots.I_SLOTS), dtype=np.int64)
        self.mf = np.zeros((B, slots.F_SLOTS))
        self.wi = np.zeros((B, W, slots.WI_SLOTS), dtype=np.int64)
        self.wf = np.zeros((B, W, slots.WF_SLOTS))
        self.ring = np.zeros((B, W, win_max), dtype=np.uint8)
        self.plant = np.zeros((B, sb.PLANT_SLOTS))
        self.know = np.zeros((B, cb.K_SLOTS))
        self.true_wire = np.zeros((B, sb.WIRE_SLOTS))
        self.model_wire = np.zeros((B, sb.WIRE_SLOTS))
        self.load = np.zeros((B, sb.LOAD_SLOTS))
        self.enc = np.zeros((B, sb.ENC_SLOTS))
        self.pgains = np.zeros((B, W, cb.PG_SLOTS))
        self.pstate = np.zeros((B, W, cb.PS_SLOTS))
        self.mgains = np.zeros((B, W, cb.MG_SLOTS))
        self.mstate = np.zeros((B, W, cb.MS_SLOTS))
        self.rise_x = np.zeros((B, 4097))
        self.rise_C = np.zeros((B, 4097))
        self.heat = np.zeros((B, win_max + 1))
        self.ref_t = np.zeros((B, W, L))
        self.ref_T = np.zeros((B, W, L))
        self.rngs = [np.random.default_rng(m.setup.seed) for m in members]
        self.chunk_ticks = np.zeros(B, dtype=np.int64)
        for b, m in enumerate(members):
            self._pack(b, m, chunk_periods)
        self.tables = tables
        self.table_parts: list[list[tuple[Array, Array, NDArray[np.uint8]]]] = (
            [[] for _ in range(B)] if tables else []
        )

    def _pack(self, b: int, m: Member, chunk_periods: int) -> None:
        setup, rig = m.setup, m.setup.rig
        know = setup.plant_knowledge()
        per = period_ticks(setup.period_ms, rig.tick_s)
        names = list(m.controllers) or [setup.controller] * rig.n_wires
        packed = _rig_arrays(rig)
        self.plant[b] = packed.plant
        self.heat[b, : len(packed.heat)] = packed.heat
        self.true_wire[b] = packed.true_wire
        self.model_wire[b] = _wire_vector(setup.model_wire)
        self.load[b] = packed.load
        self.enc[b] = packed.enc
        self.know[b], self.rise_x[b], self.rise_C[b] = _knowledge_arrays(know)
        closed = [r is not None for r in m.refs]
        self.mi[b, slots.I_WIRES] = rig.n_wires
        self.mi[b, slots.I_PERIOD_TICKS] = per
        self.mi[b, slots.I_PREHEAT] = int(setup.preheat)
        self.mi[b, slots.I_PREHEATING] = int(setup.preheat and any(closed))
        self.mi[b, slots.I_STARTED] = 0 if self.mi[b, slots.I_PREHEATING] else 1
        self.mf[b, slots.F_PERIOD_S] = know.period_ms / 1000.0
        self.mf[b, slots.F_SETTLE_LEFT] = setup.settle_s
        self.mf[b, slots.F_START_S] = 0.0
        self.mf[b, slots.F_DURATION_S] = max(r.duration_s for r in m.refs if r is not None)
        self.mf[b, slots.F_PREHEAT_MAX_S] = setup.preheat_max_s
        self.chunk_ticks[b] = chunk_periods * per
        start, counts0 = packed.start, packed.counts0
        for w in range(rig.n_wires):
            r = m.refs[w]
            wf = self.wf[b, w]
            wf[slots.WF_T] = start.T_C[w]
            wf[slots.WF_LAGGED] = start.lagged_C[w]
            wf[slots.WF_READING] = start.reading_C[w]
            wf[slots.WF_MAX_T] = -math.inf
            wf[slots.WF_XI], wf[slots.WF_XI_S] = start.xi[w], start.xi_S[w]
            wf[slots.WF_XI_A0], wf[slots.WF_XI_M0] = start.xi_A0[w], start.xi_M0[w]
            wf[slots.WF_EPS] = wf[slots.WF_HELD_EPS] = packed.eps0
            wf[slots.WF_HEAT_MARK], wf[slots.WF_COOL_MARK] = -math.inf, math.inf
            # Row 0 reads the rig's initial values.
            wf[slots.WF_HELD_MEAS] = start.reading_C[w]
            wf[slots.WF_HELD_TRUE] = start.T_C[w]
            # The model wire from STRAIGHT (backend.derived.model_strain), stepped from row 0 on.
            s0 = hysteresis.STRAIGHT
            wf[slots.WF_M_XI], wf[slots.WF_M_XI_S], wf[slots.WF_M_XI_A0], wf[slots.WF_M_XI_M0] = (
                s0.xi,
                s0.xi_S,
                s0.xi_A0,
                s0.xi_M0,
            )
            wf[slots.WF_M_HEAT_MARK], wf[slots.WF_M_COOL_MARK] = -math.inf, math.inf
            wf[slots.WF_HELD_STRAIN_MEAS] = sb.measured_strain(counts0, self.enc[b], self.model_wire[b])
            wf[slots.WF_STRAIN_MEAS_OF] = counts0
            if r is None:
                self.wi[b, w, slots.WI_CONTROLLER] = slots.CTRL_OFF
                self.wi[b, w, slots.WI_KIND] = slots.KIND_OFF
                self.wi[b, w, slots.WI_REACHED] = 1
                self.wi[b, w, slots.WI_REF_LEN] = 1
                continue
            self.wi[b, w, slots.WI_CONTROLLER] = slots.CTRL_PAPER if names[w] == "paper" else slots.CTRL_MODEL
            self.wi[b, w, slots.WI_KIND] = slots.KIND_STEPS if r.kind == "steps" else slots.KIND_OTHER
            self.wi[b, w, slots.WI_REF_LEN] = len(r.t_s)
            wf[slots.WF_DURATION_S] = r.duration_s
            self.ref_t[b, w, : len(r.t_s)] = r.t_s
            self.ref_T[b, w, : len(r.T_C)] = r.T_C
            pg, mg = m.paper_gains or PaperGains(), m.model_gains or ModelGains()
            wg = m.wire_gains[w] if w < len(m.wire_gains) else None
            if wg is not None:
                pg, mg = wg.paper, wg.model
            self.pgains[b, w] = cb.paper_gains_vector(pg)
            self.mgains[b, w] = cb.model_gains_vector(mg)

    def step(self, members: NDArray[np.int64]) -> None:
        """Draw the next chunk of noise for these members and run them through it.

        The noise and table arrays hold one row per member of this call (not of the
        whole batch), so that threads running groups of a large batch each hold only theirs."""
        conv = self.plant[members, sb.PLANT_CONVERSION].astype(np.int64)
        t0 = self.mi[members, slots.I_TICK]
        t1 = t0 + self.chunk_ticks[members]
        counts = t1 // conv - t0 // conv
        self.mi[members, slots.I_CHUNK_END] = t1
        self.mi[members, slots.I_NOISE_POS] = 0
        self.mi[members, slots.I_TABLE_POS] = 0
        noise = np.empty((len(members), int(counts.max()) if len(members) else 0, self.W))
        for g, b in enumerate(members):
            W = int(self.mi[b, slots.I_WIRES])
            self.rngs[b].standard_normal((int(counts[g]), W), out=noise[g, : counts[g], :W])
        rows = int(self.chunk_ticks[members].max()) if self.tables else 0
        tab_T = np.zeros((len(members), rows, self.W))
        tab_read = np.zeros((len(members), rows, self.W))
        tab_sw = np.zeros((len(members), rows, self.W), dtype=np.uint8)
        run_group(
            members,
            self.mi,
            self.mf,
            self.wi,
            self.wf,
            self.ring,
            self.plant,
            self.know,
            self.true_wire,
            self.model_wire,
            self.load,
            self.enc,
            self.pgains,
            self.pstate,
            self.mgains,
            self.mstate,
            self.rise_x,
            self.rise_C,
            self.heat,
            self.ref_t,
            self.ref_T,
            noise,
            tab_T,
            tab_read,
            tab_sw,
        )
        if self.tables:
            for g, b in enumerate(members):
                n, W = int(self.mi[b, slots.I_TABLE_POS]), int(self.mi[b, slots.I_WIRES])
                self.table_parts[b].append(
                    (tab_T[g, :n, :W].copy(), tab_read[g, :n, :W].copy(), tab_sw[g, :n, :W].copy())
                )

    def result(self, b: int) -> MemberResult:
        m = self.members[b]
        ticks = int(self.mi[b, slots.I_TICK])
        dt = m.setup.rig.tick_s
        if self.mi[b, slots.I_STATUS] == slots.STATUS_PREHEAT_TIMEOUT:
            error = f"preheat did not reach the first value within {m.setup.preheat_max_s:g} s"
            return MemberResult((), (), error, None, ticks, ticks * dt)
        rig = m.setup.rig
        energy = tuple(
            float(self.wi[b, w, slots.WI_ON_TICKS]) * rig.current_A**2 * rig.thermal.R_ohm * dt
            for w in range(rig.n_wires)
        )
        table = self._table(b) if self.tables else None
        if table is not None:
            return MemberResult(table.metrics(m.refs), energy, None, table, ticks, ticks * dt)
        out: list[metrics.Metrics] = []
        for w, r in enumerate(m.refs):
            wf, wi = self.wf[b, w], self.wi[b, w]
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

    def _table(self, b: int) -> RunTable:
        m = self.members[b]
        rig = m.setup.rig
        parts = self.table_parts[b]
        T_true = np.concatenate([p[0] for p in parts])
        reading = np.concatenate([p[1] for p in parts])
        switch = np.concatenate([p[2] for p in parts]).astype(np.bool_)
        start = initial_state(rig)
        n = len(switch)
        return RunTable.build(
            t_s=np.arange(n, dtype=np.float64) * rig.tick_s,
            start_s=float(self.mf[b, slots.F_START_S]),
            refs=m.refs,
            switch=switch,
            T_meas_C=as_the_loop_reads(reading, start.reading_C, rig),
            T_true_C=as_the_loop_reads(T_true, start.T_C, rig),
            encoder_counts=as_the_loop_reads(
                counts_from_strain(wire_strains(T_true, start, rig)[0], rig),
                encoder_counts(start.T_C, rig),
                rig,
            ),
            period_ticks=int(self.mi[b, slots.I_PERIOD_TICKS]),
            rig=rig,
            model_wire=m.setup.model_wire,
        )


def run_batch(
    members: Sequence[Member], *, tables: bool = False, chunk_periods: int = 100, threads: int = 1
) -> list[MemberResult]:
    """Run every member to its end; results in the members' order.

    tables: also build each member's per-tick RunTable (memory per tick).
    chunk_periods: PWM periods of noise drawn per member between compiled calls.
    threads: members run on this many threads (the compiled loop releases the GIL), in groups
    of about B / (8 threads) that each thread takes as it finishes one, so that a thread slowed
    by other work on its core, or given the longer members, does not hold up the others.
    """
    if not members:
        return []
    if chunk_periods < 1 or threads < 1:
        raise ValueError("chunk_periods and threads must be >= 1")
    batch = _Batch(members, tables, chunk_periods)
    n_groups = min(batch.B, threads * GROUPS_PER_THREAD) if threads > 1 else 1
    groups = np.array_split(np.arange(batch.B, dtype=np.int64), n_groups)

    def drive(group: NDArray[np.int64]) -> None:
        running = group
        while len(running):
            batch.step(running)
            running = running[batch.mi[running, slots.I_STATUS] == slots.STATUS_RUNNING]

    if threads == 1:
        drive(groups[0])
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(drive, groups))
    return [batch.result(b) for b in range(batch.B)]
