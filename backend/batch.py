"""The batch simulator: many independent headless runs in one compiled pass.

Each member of a batch is a whole headless run (`backend.headless.run`): its
own rig (plant variations), what its controller believes of the rig, its
controllers and gains, its trajectories, its seed, its period, with or
without the preheat. A compiled loop (numba) runs every member's periods
and ticks: the program (`control.program.RunProgram`), the controllers
(`control.batch`, the same arithmetic as `paper_step` / `model_step`), the
plant (`sim.batch`, the same as `sim.rig.advance`) and the paper's figures
(`backend.metrics`) accumulated row by row, so that memory stays one state
per run; per-tick tables only when asked for.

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
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from smalab.backend import metrics
from smalab.backend.control import batch as cb
from smalab.backend.control.controllers import ControllerName
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.program import WireGains
from smalab.backend.control.schedule import period_ticks
from smalab.backend.headless import RunSetup, as_the_loop_reads
from smalab.backend.runtable import RunTable
from smalab.backend.trajectories import Sampled
from smalab.sim import batch as sb
from smalab.sim import thermal
from smalab.sim.rig import check_load, encoder_counts, initial_state, window_ticks

Array = NDArray[np.float64]

# Member ints.
I_WIRES, I_PERIOD_TICKS, I_PREHEAT, I_TICK, I_PERIODS, I_STATUS, I_PREHEATING, I_STARTED = range(8)
I_CHUNK_END, I_NOISE_POS, I_TABLE_POS = 8, 9, 10
I_SLOTS = 11
# Member floats.
F_PERIOD_S, F_SETTLE_LEFT, F_START_S, F_DURATION_S, F_PREHEAT_MAX_S = range(5)
F_SLOTS = 5
# Wire ints.
WI_CONTROLLER, WI_KIND, WI_REF_LEN, WI_REACHED, WI_ON_IN_WINDOW, WI_SEGMENT, WI_HIT = range(7)
WI_SEEN, WI_REACHED_STEPS, WI_REF_IDX, WI_ON_TICKS = 7, 8, 9, 10
WI_SLOTS = 11
# Wire floats.
WF_T, WF_LAGGED, WF_READING, WF_DURATION_S = range(4)
WF_HELD_MEAS, WF_HELD_TRUE, WF_HELD_STRAIN_MODEL, WF_HELD_STRAIN_MEAS = range(4, 8)
WF_TARGET, WF_START_VALUE, WF_PREV_MEAS, WF_UP = range(8, 12)
WF_SUM_MEAS, WF_SUM_TRUE, WF_SUM_STRAIN, WF_COUNT, WF_MAX_T = range(12, 17)
WF_SLOTS = 17

CTRL_OFF, CTRL_PAPER, CTRL_MODEL = -1, 0, 1
KIND_OFF, KIND_STEPS, KIND_OTHER = 0, 1, 2
STATUS_RUNNING, STATUS_DONE, STATUS_PREHEAT_TIMEOUT = 0, 1, 2
TOL_S = 1e-9  # the tolerances of control.program, control.controllers and backend.metrics


def _jit(fn: Any) -> Any:
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_jit
def _ref(t_s: Array, T_C: Array, n: int, t: float) -> float:
    """Sampled.reference_scalar: the zero-order-hold reference at t."""
    i = int(np.searchsorted(t_s[:n], t, side="right")) - 1
    return float(T_C[min(max(i, 0), n - 1)])


@_jit
def _update_held(
    wf: Array, b: int, w: int, model_wire: Array, true_wire: Array, load: Array, enc: Array
) -> None:
    """What the loop reads until the next conversion: the reading, the truth and both strains."""
    wf[b, w, WF_HELD_MEAS] = wf[b, w, WF_READING]
    wf[b, w, WF_HELD_TRUE] = wf[b, w, WF_T]
    counts = sb.encoder_counts(wf[b, w, WF_T], load, true_wire, enc)
    wf[b, w, WF_HELD_STRAIN_MODEL] = sb.strain(wf[b, w, WF_READING], load[sb.LOAD_SIGMA], model_wire)
    wf[b, w, WF_HELD_STRAIN_MEAS] = sb.measured_strain(counts, enc, model_wire)


@_jit
def _row(
    wf: Array,
    wi_: NDArray[np.int64],
    ref_t: Array,
    ref_T: Array,
    b: int,
    w: int,
    t_traj: float,
    started: bool,
) -> None:
    """One table row's contribution to the paper's figures (backend.metrics.compute)."""
    T_meas = wf[b, w, WF_HELD_MEAS]
    T_true = wf[b, w, WF_HELD_TRUE]
    if wi_[b, w, WI_KIND] == KIND_OFF:
        wf[b, w, WF_MAX_T] = max(wf[b, w, WF_MAX_T], T_true)
        return
    if not started or not (t_traj >= -TOL_S and t_traj < wf[b, w, WF_DURATION_S] - TOL_S):
        return
    n = wi_[b, w, WI_REF_LEN]
    # Sampled.reference_at(t + 1e-9), walking forward: t only grows.
    t_look = max(t_traj, 0.0) + TOL_S
    i = wi_[b, w, WI_REF_IDX]
    while i + 1 < n and ref_t[b, w, i + 1] <= t_look:
        i += 1
    wi_[b, w, WI_REF_IDX] = i
    T_ref = ref_T[b, w, i]
    wf[b, w, WF_MAX_T] = max(wf[b, w, WF_MAX_T], T_true)
    if wi_[b, w, WI_KIND] == KIND_STEPS:
        seg = wi_[b, w, WI_SEGMENT]
        while seg + 1 < n and t_traj >= ref_t[b, w, seg + 1] - TOL_S:
            seg += 1
        if wi_[b, w, WI_SEEN] == 0 or seg != wi_[b, w, WI_SEGMENT]:
            # A new step: its set-point, and the direction from the row before it.
            wf[b, w, WF_START_VALUE] = wf[b, w, WF_PREV_MEAS] if wi_[b, w, WI_SEEN] != 0 else T_meas
            wf[b, w, WF_TARGET] = ref_T[b, w, seg]
            wf[b, w, WF_UP] = 1.0 if wf[b, w, WF_TARGET] >= wf[b, w, WF_START_VALUE] else 0.0
            wi_[b, w, WI_HIT] = 0
            wi_[b, w, WI_SEGMENT] = seg
    elif wi_[b, w, WI_SEEN] == 0:
        wf[b, w, WF_TARGET] = T_ref  # the first value, reached from below
        wf[b, w, WF_UP] = 1.0
    wi_[b, w, WI_SEEN] = 1
    wf[b, w, WF_PREV_MEAS] = T_meas
    if wi_[b, w, WI_HIT] == 0:
        if (T_meas >= wf[b, w, WF_TARGET]) if wf[b, w, WF_UP] != 0.0 else (T_meas <= wf[b, w, WF_TARGET]):
            wi_[b, w, WI_HIT] = 1
            wi_[b, w, WI_REACHED_STEPS] += 1
    if wi_[b, w, WI_HIT] != 0:
        d = T_meas - T_ref
        wf[b, w, WF_SUM_MEAS] += d * d
        d = T_true - T_ref
        wf[b, w, WF_SUM_TRUE] += d * d
        d = wf[b, w, WF_HELD_STRAIN_MODEL] - wf[b, w, WF_HELD_STRAIN_MEAS]
        wf[b, w, WF_SUM_STRAIN] += d * d
        wf[b, w, WF_COUNT] += 1.0


@_jit
def _run_member(
    b: int,
    mi: NDArray[np.int64],
    mf: Array,
    wi: NDArray[np.int64],
    wf: Array,
    ring: NDArray[np.uint8],
    plant: Array,
    know: Array,
    true_wire: Array,
    model_wire: Array,
    load: Array,
    enc: Array,
    pgains: Array,
    pstate: Array,
    mgains: Array,
    mstate: Array,
    rise_x: Array,
    rise_C: Array,
    heat: Array,
    ref_t: Array,
    ref_T: Array,
    noise: Array,
    tab_T: Array,
    tab_read: Array,
    tab_sw: NDArray[np.uint8],
) -> None:
    """Run member b until it finishes or its chunk of noise ends (at a period boundary)."""
    W = mi[b, I_WIRES]
    per = mi[b, I_PERIOD_TICKS]
    period_s = mf[b, F_PERIOD_S]
    dt = plant[b, sb.PLANT_TICK_S]
    tick_ms = dt * 1000.0
    conv = int(plant[b, sb.PLANT_CONVERSION])
    win = int(plant[b, sb.PLANT_WINDOW])
    amb = plant[b, sb.PLANT_AMBIENT_C]
    alpha = plant[b, sb.PLANT_ALPHA]
    beta = plant[b, sb.PLANT_BETA]
    lag = plant[b, sb.PLANT_LAG_S]
    gamma = plant[b, sb.PLANT_GAMMA]
    one_minus_gamma = plant[b, sb.PLANT_ONE_MINUS_GAMMA]
    noise_C = plant[b, sb.PLANT_NOISE_C]
    quant = plant[b, sb.PLANT_QUANT_C]
    widths = np.zeros(W)
    ticks_on = np.zeros(W, dtype=np.int64)
    starts = np.zeros(W, dtype=np.int64)
    y = np.zeros(W)
    record = tab_T.shape[1] > 0
    while mi[b, I_STATUS] == STATUS_RUNNING and mi[b, I_TICK] < mi[b, I_CHUNK_END]:
        # control.program.RunProgram.next_period
        periods = mi[b, I_PERIODS]
        now = periods * period_s
        if mi[b, I_PREHEATING] != 0:
            all_reached = True
            for w in range(W):
                if wi[b, w, WI_KIND] != KIND_OFF and wi[b, w, WI_REACHED] == 0:
                    if wf[b, w, WF_READING] >= ref_T[b, w, 0]:
                        wi[b, w, WI_REACHED] = 1
                if wi[b, w, WI_REACHED] == 0:
                    all_reached = False
            if all_reached:
                if mf[b, F_SETTLE_LEFT] <= 1e-9:
                    mi[b, I_PREHEATING] = 0
                    mi[b, I_STARTED] = 1
                    mf[b, F_START_S] = now
                mf[b, F_SETTLE_LEFT] -= period_s
            elif now >= mf[b, F_PREHEAT_MAX_S]:
                mi[b, I_STATUS] = STATUS_PREHEAT_TIMEOUT
                return
        t = periods * period_s - mf[b, F_START_S] if mi[b, I_STARTED] != 0 else 0.0
        if mi[b, I_PREHEATING] == 0 and t >= mf[b, F_DURATION_S] - 1e-9:
            mi[b, I_STATUS] = STATUS_DONE
            return
        for w in range(W):
            widths[w] = 0.0
            c = wi[b, w, WI_CONTROLLER]
            n = wi[b, w, WI_REF_LEN]
            if c == CTRL_OFF or not t < wf[b, w, WF_DURATION_S]:
                continue
            T_meas = wf[b, w, WF_READING]
            if c == CTRL_PAPER:
                T_d = _ref(ref_t[b, w], ref_T[b, w], n, t + TOL_S)
                widths[w] = cb.paper_decide(pstate[b, w], pgains[b, w], know[b], T_d, T_meas, ref_T[b, w, 0])
            else:
                P_s = know[b, cb.K_PERIOD_MS] / 1000.0
                T_now = _ref(ref_t[b, w], ref_T[b, w], n, t + TOL_S)
                t_ahead = t + P_s + mgains[b, w, cb.MG_LEAD]
                T_ahead = _ref(ref_t[b, w], ref_T[b, w], n, t_ahead + TOL_S)
                t_back = t_ahead - mgains[b, w, cb.MG_KICK_WINDOW]
                T_back = _ref(ref_t[b, w], ref_T[b, w], n, t_back + TOL_S)
                widths[w] = cb.model_decide(
                    mstate[b, w], mgains[b, w], know[b], rise_x[b], rise_C[b], T_meas, T_now, T_ahead, T_back
                )
        mi[b, I_PERIODS] = periods + 1
        # control.schedule.lay_windows: whole ticks, one wire after another.
        total = 0
        for w in range(W):
            ticks_on[w] = max(0, int(np.rint(widths[w] / tick_ms)))
            total += ticks_on[w]
        if total > per:
            for w in range(W):
                ticks_on[w] = ticks_on[w] * per // total
        acc = 0
        for w in range(W):
            starts[w] = acc
            acc += ticks_on[w]
            y[w] = wf[b, w, WF_T] - amb
        started = mi[b, I_STARTED] != 0
        start_s = mf[b, F_START_S]
        k = mi[b, I_TICK]
        phase = k % conv  # k's place in the RTD's conversion cycle
        pos = k % win  # k's slot in the power window's ring
        noise_pos = mi[b, I_NOISE_POS]
        table_pos = mi[b, I_TABLE_POS]
        for j in range(per):
            # The row the loop records at the start of tick k (headless.as_the_loop_reads).
            if phase == 0 and k > 0:
                for w in range(W):
                    _update_held(wf, b, w, model_wire[b], true_wire[b], load[b], enc[b])
            t_traj = k * dt - start_s
            for w in range(W):
                _row(wf, wi, ref_t, ref_T, b, w, t_traj, started)
            # The plant over tick k (sim.rig.advance).
            convert = phase == conv - 1
            for w in range(W):
                on = j >= starts[w] and j < starts[w] + ticks_on[w]
                count = wi[b, w, WI_ON_IN_WINDOW] + (1 if on else 0) - ring[b, w, pos]
                wi[b, w, WI_ON_IN_WINDOW] = count
                ring[b, w, pos] = 1 if on else 0
                u = heat[b, count] if on else 0.0
                if on:
                    wi[b, w, WI_ON_TICKS] += 1
                y[w] = beta * u + alpha * y[w]
                T = y[w] + amb
                wf[b, w, WF_T] = T
                if lag > 0:
                    wf[b, w, WF_LAGGED] = one_minus_gamma * T + gamma * wf[b, w, WF_LAGGED]
                else:
                    wf[b, w, WF_LAGGED] = T
                if convert:
                    raw = wf[b, w, WF_LAGGED] + noise_C * noise[b, noise_pos, w]
                    if quant > 0.0:
                        raw = np.rint(raw / quant) * quant
                    wf[b, w, WF_READING] = raw
                if record:
                    tab_T[b, table_pos, w] = T
                    tab_read[b, table_pos, w] = wf[b, w, WF_READING]
                    tab_sw[b, table_pos, w] = 1 if on else 0
            if convert:
                noise_pos += 1
            table_pos += 1
            k += 1
            phase = 0 if phase == conv - 1 else phase + 1
            pos = 0 if pos == win - 1 else pos + 1
        mi[b, I_TICK] = k
        mi[b, I_NOISE_POS] = noise_pos
        mi[b, I_TABLE_POS] = table_pos if record else 0


@_jit
def _run_all(
    members: NDArray[np.int64],
    mi: NDArray[np.int64],
    mf: Array,
    wi: NDArray[np.int64],
    wf: Array,
    ring: NDArray[np.uint8],
    plant: Array,
    know: Array,
    true_wire: Array,
    model_wire: Array,
    load: Array,
    enc: Array,
    pgains: Array,
    pstate: Array,
    mgains: Array,
    mstate: Array,
    rise_x: Array,
    rise_C: Array,
    heat: Array,
    ref_t: Array,
    ref_T: Array,
    noise: Array,
    tab_T: Array,
    tab_read: Array,
    tab_sw: NDArray[np.uint8],
) -> None:
    for b in members:
        _run_member(
            b,
            mi,
            mf,
            wi,
            wf,
            ring,
            plant,
            know,
            true_wire,
            model_wire,
            load,
            enc,
            pgains,
            pstate,
            mgains,
            mstate,
            rise_x,
            rise_C,
            heat,
            ref_t,
            ref_T,
            noise,
            tab_T,
            tab_read,
            tab_sw,
        )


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


class _Batch:
    """The packed arrays of a batch and its noise generators."""

    def __init__(self, members: Sequence[Member], tables: bool, chunk_periods: int) -> None:
        for m in members:
            _check_member(m)
        self.members = list(members)
        B = len(members)
        W = max(m.setup.rig.n_wires for m in members)
        L = max(len(r.t_s) for m in members for r in m.refs if r is not None)
        win_max = max(int(sb.plant_vector(m.setup.rig)[sb.PLANT_WINDOW]) for m in members)
        self.B, self.W = B, W
        self.mi = np.zeros((B, I_SLOTS), dtype=np.int64)
        self.mf = np.zeros((B, F_SLOTS))
        self.wi = np.zeros((B, W, WI_SLOTS), dtype=np.int64)
        self.wf = np.zeros((B, W, WF_SLOTS))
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
        self.table_parts: list[list[tuple[Array, Array, NDArray[np.uint8]]]] = [[] for _ in range(B)]

    def _pack(self, b: int, m: Member, chunk_periods: int) -> None:
        setup, rig = m.setup, m.setup.rig
        know = setup.plant_knowledge()
        per = period_ticks(setup.period_ms, rig.tick_s)
        names = list(m.controllers) or [setup.controller] * rig.n_wires
        self.plant[b] = sb.plant_vector(rig)
        self.heat[b, : window_ticks(rig) + 1] = sb.heating_table(rig)
        self.true_wire[b] = sb.wire_vector(rig.true_wire)
        self.model_wire[b] = sb.wire_vector(setup.model_wire)
        self.load[b] = sb.load_vector(rig.load)
        self.enc[b] = sb.encoder_vector(rig.encoder)
        th = know.thermal
        self.know[b] = [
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
        self.rise_x[b], self.rise_C[b] = thermal.rise_table(th, know.current_A**2)
        closed = [r is not None for r in m.refs]
        self.mi[b, I_WIRES] = rig.n_wires
        self.mi[b, I_PERIOD_TICKS] = per
        self.mi[b, I_PREHEAT] = int(setup.preheat)
        self.mi[b, I_PREHEATING] = int(setup.preheat and any(closed))
        self.mi[b, I_STARTED] = 0 if self.mi[b, I_PREHEATING] else 1
        self.mf[b, F_PERIOD_S] = know.period_ms / 1000.0
        self.mf[b, F_SETTLE_LEFT] = setup.settle_s
        self.mf[b, F_START_S] = 0.0
        self.mf[b, F_DURATION_S] = max(r.duration_s for r in m.refs if r is not None)
        self.mf[b, F_PREHEAT_MAX_S] = setup.preheat_max_s
        self.chunk_ticks[b] = chunk_periods * per
        start = initial_state(rig)
        counts0 = float(encoder_counts(start.T_C, rig)[0])
        for w in range(rig.n_wires):
            r = m.refs[w]
            wf = self.wf[b, w]
            wf[WF_T] = start.T_C[w]
            wf[WF_LAGGED] = start.lagged_C[w]
            wf[WF_READING] = start.reading_C[w]
            wf[WF_MAX_T] = -math.inf
            # Row 0 reads the rig's initial values.
            wf[WF_HELD_MEAS] = start.reading_C[w]
            wf[WF_HELD_TRUE] = start.T_C[w]
            wf[WF_HELD_STRAIN_MODEL] = sb.strain(start.reading_C[w], rig.load.sigma_MPa, self.model_wire[b])
            wf[WF_HELD_STRAIN_MEAS] = sb.measured_strain(counts0, self.enc[b], self.model_wire[b])
            if r is None:
                self.wi[b, w, WI_CONTROLLER] = CTRL_OFF
                self.wi[b, w, WI_KIND] = KIND_OFF
                self.wi[b, w, WI_REACHED] = 1
                self.wi[b, w, WI_REF_LEN] = 1
                continue
            self.wi[b, w, WI_CONTROLLER] = CTRL_PAPER if names[w] == "paper" else CTRL_MODEL
            self.wi[b, w, WI_KIND] = KIND_STEPS if r.kind == "steps" else KIND_OTHER
            self.wi[b, w, WI_REF_LEN] = len(r.t_s)
            wf[WF_DURATION_S] = r.duration_s
            self.ref_t[b, w, : len(r.t_s)] = r.t_s
            self.ref_T[b, w, : len(r.T_C)] = r.T_C
            pg, mg = m.paper_gains or PaperGains(), m.model_gains or ModelGains()
            wg = m.wire_gains[w] if w < len(m.wire_gains) else None
            if wg is not None:
                pg, mg = wg.paper, wg.model
            self.pgains[b, w] = cb.paper_gains_vector(pg)
            self.mgains[b, w] = cb.model_gains_vector(mg)

    def step(self, members: NDArray[np.int64]) -> None:
        """Draw the next chunk of noise for these members and run them through it."""
        conv = self.plant[:, sb.PLANT_CONVERSION].astype(np.int64)
        counts = np.zeros(self.B, dtype=np.int64)
        for b in members:
            t0 = int(self.mi[b, I_TICK])
            t1 = t0 + int(self.chunk_ticks[b])
            counts[b] = t1 // conv[b] - t0 // conv[b]
            self.mi[b, I_CHUNK_END] = t1
            self.mi[b, I_NOISE_POS] = 0
            self.mi[b, I_TABLE_POS] = 0
        noise = np.zeros((self.B, int(counts.max()) if len(members) else 0, self.W))
        for b in members:
            W = int(self.mi[b, I_WIRES])
            noise[b, : counts[b], :W] = self.rngs[b].standard_normal((int(counts[b]), W))
        rows = int(self.chunk_ticks.max()) if self.tables else 0
        tab_T = np.zeros((self.B, rows, self.W))
        tab_read = np.zeros((self.B, rows, self.W))
        tab_sw = np.zeros((self.B, rows, self.W), dtype=np.uint8)
        _run_all(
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
            for b in members:
                n, W = int(self.mi[b, I_TABLE_POS]), int(self.mi[b, I_WIRES])
                self.table_parts[b].append(
                    (tab_T[b, :n, :W].copy(), tab_read[b, :n, :W].copy(), tab_sw[b, :n, :W].copy())
                )

    def result(self, b: int) -> MemberResult:
        m = self.members[b]
        ticks = int(self.mi[b, I_TICK])
        dt = m.setup.rig.tick_s
        if self.mi[b, I_STATUS] == STATUS_PREHEAT_TIMEOUT:
            error = f"preheat did not reach the first value within {m.setup.preheat_max_s:g} s"
            return MemberResult((), (), error, None, ticks, ticks * dt)
        rig = m.setup.rig
        energy = tuple(
            float(self.wi[b, w, WI_ON_TICKS]) * rig.current_A**2 * rig.thermal.R_ohm * dt
            for w in range(rig.n_wires)
        )
        table = self._table(b) if self.tables else None
        if table is not None:
            return MemberResult(table.metrics(m.refs), energy, None, table, ticks, ticks * dt)
        out: list[metrics.Metrics] = []
        for w, r in enumerate(m.refs):
            wf, wi = self.wf[b, w], self.wi[b, w]
            if r is None:
                out.append(metrics.held_off(np.array([wf[WF_MAX_T]]), np.array([wf[WF_MAX_T]])))
                continue
            count = wf[WF_COUNT]

            def rms(total: float, count: float = count) -> float:
                return math.sqrt(total / count) if count > 0 else math.nan

            out.append(
                metrics.Metrics(
                    kind=r.kind,
                    rms_temperature_error_C=rms(wf[WF_SUM_MEAS]),
                    rms_temperature_error_true_C=rms(wf[WF_SUM_TRUE]),
                    rms_strain_error=rms(wf[WF_SUM_STRAIN]),
                    max_temperature_C=float(wf[WF_MAX_T]) if math.isfinite(wf[WF_MAX_T]) else math.nan,
                    counted_s=float(count * dt),
                    steps_reached=int(wi[WI_REACHED_STEPS]) if r.kind == "steps" else None,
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
            start_s=float(self.mf[b, F_START_S]),
            refs=m.refs,
            switch=switch,
            T_meas_C=as_the_loop_reads(reading, start.reading_C, rig),
            T_true_C=as_the_loop_reads(T_true, start.T_C, rig),
            encoder_counts=as_the_loop_reads(
                encoder_counts(T_true, rig), encoder_counts(start.T_C, rig), rig
            ),
            period_ticks=int(self.mi[b, I_PERIOD_TICKS]),
            rig=rig,
            model_wire=m.setup.model_wire,
        )


def run_batch(
    members: Sequence[Member], *, tables: bool = False, chunk_periods: int = 100, threads: int = 1
) -> list[MemberResult]:
    """Run every member to its end; results in the members' order.

    tables: also build each member's per-tick RunTable (memory per tick).
    chunk_periods: PWM periods of noise drawn per member between compiled calls.
    threads: members split over this many threads (the compiled loop releases the GIL).
    """
    if not members:
        return []
    if chunk_periods < 1 or threads < 1:
        raise ValueError("chunk_periods and threads must be >= 1")
    batch = _Batch(members, tables, chunk_periods)
    groups = [g for g in np.array_split(np.arange(batch.B, dtype=np.int64), threads) if len(g)]

    def drive(group: NDArray[np.int64]) -> None:
        running = group
        while len(running):
            batch.step(running)
            running = running[batch.mi[running, I_STATUS] == STATUS_RUNNING]

    if len(groups) == 1:
        drive(groups[0])
    else:
        with ThreadPoolExecutor(len(groups)) as pool:
            list(pool.map(drive, groups))
    return [batch.result(b) for b in range(batch.B)]
