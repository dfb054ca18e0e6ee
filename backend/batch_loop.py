"""The batch simulator's compiled loop: members and their PWM periods (numba).

`backend.batch_state` packs a batch into flat arrays (`backend.batch_slots`) and
calls `run_group`; this runs each member's periods: the program
(`control.program.RunProgram.next_period`: preheat, settle, the trajectory
clock), the controllers (`control.batch`), the window layout
(`control.schedule.lay_windows`), then each wire's ticks of the period
(`backend.batch_wire`). Pure: no clock, no I/O; time is the tick count.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.batch_slots import (
    CTRL_OFF,
    CTRL_PAPER,
    F_DURATION_S,
    F_PERIOD_S,
    F_PREHEAT_MAX_S,
    F_SETTLE_LEFT,
    F_START_S,
    I_CHUNK_END,
    I_NOISE_POS,
    I_PERIOD_TICKS,
    I_PERIODS,
    I_PREHEATING,
    I_STARTED,
    I_STATUS,
    I_TABLE_POS,
    I_TICK,
    I_WIRES,
    KIND_OFF,
    STATUS_DONE,
    STATUS_PREHEAT_TIMEOUT,
    STATUS_RUNNING,
    TOL_S,
    WF_DURATION_S,
    WF_READING,
    WI_CONTROLLER,
    WI_KIND,
    WI_REACHED,
    WI_REF_LEN,
)
from smalab.backend.batch_wire import wire_period
from smalab.backend.control import batch as cb
from smalab.backend.control.program import PREHEAT_REACHED_C
from smalab.sim import batch as sb
from smalab.sim.kernel_jit import kernel_jit

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Bytes = NDArray[np.uint8]


def _jit(fn: Any) -> Any:
    return kernel_jit(fn)


@_jit
def _ref(t_s: Array, T_C: Array, n: int, t: float) -> float:
    """Sampled.reference_scalar: the zero-order-hold reference at t."""
    i = int(np.searchsorted(t_s[:n], t, side="right")) - 1
    return float(T_C[min(max(i, 0), n - 1)])


@_jit
def _decide(
    b: int,
    w: int,
    t: float,
    wi: Ints,
    wf: Array,
    know: Array,
    pgains: Array,
    pstate: Array,
    mgains: Array,
    mstate: Array,
    rise_x: Array,
    rise_C: Array,
    ref_t: Array,
    ref_T: Array,
) -> float:
    """One wire's width for the period starting at trajectory time t (ms; 0 when off)."""
    c = wi[b, w, WI_CONTROLLER]
    n = wi[b, w, WI_REF_LEN]
    if c == CTRL_OFF or not t < wf[b, w, WF_DURATION_S]:
        return 0.0
    T_meas = wf[b, w, WF_READING]
    if c == CTRL_PAPER:
        T_d = _ref(ref_t[b, w], ref_T[b, w], n, t + TOL_S)
        return float(cb.paper_decide(pstate[b, w], pgains[b, w], know[b], T_d, T_meas, ref_T[b, w, 0]))
    P_s = know[b, cb.K_PERIOD_MS] / 1000.0
    T_now = _ref(ref_t[b, w], ref_T[b, w], n, t + TOL_S)
    t_ahead = t + P_s + mgains[b, w, cb.MG_LEAD]
    T_ahead = _ref(ref_t[b, w], ref_T[b, w], n, t_ahead + TOL_S)
    T_back = _ref(ref_t[b, w], ref_T[b, w], n, t_ahead - mgains[b, w, cb.MG_KICK_WINDOW] + TOL_S)
    return float(
        cb.model_decide(
            mstate[b, w], mgains[b, w], know[b], rise_x[b], rise_C[b], T_meas, T_now, T_ahead, T_back
        )
    )


@_jit
def _preheat_period(b: int, now: float, mi: Ints, mf: Array, wi: Ints, wf: Array, ref_T: Array) -> None:
    """RunProgram.next_period's preheat: hold until every wire has reached its first value,
    then settle; a preheat past its time limit ends the member."""
    all_reached = True
    for w in range(mi[b, I_WIRES]):
        if wi[b, w, WI_KIND] != KIND_OFF and wi[b, w, WI_REACHED] == 0:
            if wf[b, w, WF_READING] >= ref_T[b, w, 0] - PREHEAT_REACHED_C:  # as RunProgram's
                wi[b, w, WI_REACHED] = 1
        if wi[b, w, WI_REACHED] == 0:
            all_reached = False
    if all_reached:
        if mf[b, F_SETTLE_LEFT] <= 1e-9:
            mi[b, I_PREHEATING] = 0
            mi[b, I_STARTED] = 1
            mf[b, F_START_S] = now
        mf[b, F_SETTLE_LEFT] -= mf[b, F_PERIOD_S]
    elif now >= mf[b, F_PREHEAT_MAX_S]:
        mi[b, I_STATUS] = STATUS_PREHEAT_TIMEOUT


@_jit
def _run_member(
    b: int,
    g: int,
    mi: Ints,
    mf: Array,
    wi: Ints,
    wf: Array,
    ring: Bytes,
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
    tab_sw: Bytes,
) -> None:
    """Run member b (row g of this call's noise and tables) until it finishes or its chunk of
    noise ends (at a period boundary)."""
    W = mi[b, I_WIRES]
    per = mi[b, I_PERIOD_TICKS]
    period_s = mf[b, F_PERIOD_S]
    tick_ms = plant[b, sb.PLANT_TICK_S] * 1000.0
    conv = int(plant[b, sb.PLANT_CONVERSION])
    widths = np.zeros(W)
    ticks_on = np.zeros(W, dtype=np.int64)
    while mi[b, I_STATUS] == STATUS_RUNNING and mi[b, I_TICK] < mi[b, I_CHUNK_END]:
        # control.program.RunProgram.next_period
        periods = mi[b, I_PERIODS]
        now = periods * period_s
        if mi[b, I_PREHEATING] != 0:
            _preheat_period(b, now, mi, mf, wi, wf, ref_T)
            if mi[b, I_STATUS] != STATUS_RUNNING:
                return
        t = periods * period_s - mf[b, F_START_S] if mi[b, I_STARTED] != 0 else 0.0
        if mi[b, I_PREHEATING] == 0 and t >= mf[b, F_DURATION_S] - 1e-9:
            mi[b, I_STATUS] = STATUS_DONE
            return
        for w in range(W):
            widths[w] = _decide(
                b, w, t, wi, wf, know, pgains, pstate, mgains, mstate, rise_x, rise_C, ref_t, ref_T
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
        started = mi[b, I_STARTED] != 0
        first = 0
        for w in range(W):
            wire_period(
                b,
                w,
                g,
                first,
                ticks_on[w],
                started,
                mi,
                mf,
                wi,
                wf,
                ring,
                plant,
                true_wire,
                model_wire,
                load,
                enc,
                heat,
                ref_t,
                ref_T,
                noise,
                tab_T,
                tab_read,
                tab_sw,
            )
            first += ticks_on[w]
        k = mi[b, I_TICK]
        mi[b, I_NOISE_POS] += (k + per) // conv - k // conv
        mi[b, I_TABLE_POS] = mi[b, I_TABLE_POS] + per if tab_T.shape[1] > 0 else 0
        mi[b, I_TICK] = k + per


@_jit
def run_group(
    members: Ints,
    mi: Ints,
    mf: Array,
    wi: Ints,
    wf: Array,
    ring: Bytes,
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
    tab_sw: Bytes,
) -> None:
    """Run these members through their chunk; noise and tables hold one row per member, in order."""
    for g in range(len(members)):
        _run_member(
            members[g],
            g,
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
