"""The batch simulator's innermost loop: one wire of one member over one PWM period.

Per tick: the row the loop records (`headless.as_the_loop_reads`), its
contribution to the paper's figures (`backend.metrics.compute`), then the
plant over the tick (`sim.rig.advance`, via `sim.batch`). Called by
`backend.batch_loop` once per wire and period: within a period the wires
are independent (their windows are laid out before it), so the wire's state
is loaded into local variables (kept in registers, not re-read from the
state arrays every tick) and written back at the period's end.

The strains a row's strain figure needs are the costliest part of a tick.
The model strain is the model wire (`sim.hysteresis_jit`, as
`backend.derived.model_strain` runs it) stepped at every row's reading, its
history carried in the wire's slots from period to period (with its exact
shortcuts, mostly two comparisons a tick), its strain (Eq. 3) read only by a
counted row. The encoder's (Eqs. 1, 2: arctan2, arccos, cos and sin) is
evaluated only when a counted row reads it, at most once per RTD conversion,
and reused while its encoder count is unchanged. The same operations in the same order as the headless run: a
batch of one equals it bit for bit (tests/unit/test_batch.py). Pure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.batch_slots import (
    F_START_S,
    I_NOISE_POS,
    I_PERIOD_TICKS,
    I_TABLE_POS,
    I_TICK,
    KIND_OFF,
    KIND_STEPS,
    TOL_S,
    WF_COOL_MARK,
    WF_COUNT,
    WF_DURATION_S,
    WF_EPS,
    WF_HEAT_MARK,
    WF_HELD_EPS,
    WF_HELD_MEAS,
    WF_HELD_STRAIN_MEAS,
    WF_HELD_STRAIN_MODEL,
    WF_HELD_TRUE,
    WF_LAGGED,
    WF_M_COOL_MARK,
    WF_M_HEAT_MARK,
    WF_M_XI,
    WF_M_XI_A0,
    WF_M_XI_M0,
    WF_M_XI_S,
    WF_MAX_T,
    WF_PREV_MEAS,
    WF_READING,
    WF_START_VALUE,
    WF_STRAIN_MEAS_OF,
    WF_SUM_MEAS,
    WF_SUM_STRAIN,
    WF_SUM_TRUE,
    WF_T,
    WF_TARGET,
    WF_UP,
    WF_XI,
    WF_XI_A0,
    WF_XI_M0,
    WF_XI_S,
    WI_HIT,
    WI_KIND,
    WI_ON_IN_WINDOW,
    WI_ON_TICKS,
    WI_REACHED_STEPS,
    WI_REF_IDX,
    WI_REF_LEN,
    WI_SEEN,
    WI_SEGMENT,
    WI_STRAIN_STALE,
)
from smalab.sim import batch as sb
from smalab.sim import hysteresis_jit as hj
from smalab.sim.kernel_jit import kernel_jit

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Bytes = NDArray[np.uint8]


def _jit(fn: Any) -> Any:
    return kernel_jit(fn)


@_jit
def _next_t(ref_t: Array, i: int, n: int, offset: float) -> float:
    """ref_t[i + 1] + offset, or +inf past the last sample: the next time a walk moves on."""
    return ref_t[i + 1] + offset if i + 1 < n else math.inf


@_jit
def wire_period(
    b: int,
    w: int,
    g: int,
    first: int,
    on_ticks: int,
    started: bool,
    mi: Ints,
    mf: Array,
    wi: Ints,
    wf: Array,
    ring: Bytes,
    plant: Array,
    true_wire: Array,
    model_wire: Array,
    load: Array,
    enc: Array,
    heat: Array,
    ref_t: Array,
    ref_T: Array,
    noise: Array,
    tab_T: Array,
    tab_read: Array,
    tab_sw: Bytes,
) -> None:
    """Wire w of member b over one PWM period (switched on for ticks first..first+on_ticks-1):
    each tick's row and its figures, then the plant over the tick. The state lives in locals
    for the period and is written back at its end."""
    per = mi[b, I_PERIOD_TICKS]
    dt = plant[b, sb.PLANT_TICK_S]
    conv = int(plant[b, sb.PLANT_CONVERSION])
    win = int(plant[b, sb.PLANT_WINDOW])
    amb = plant[b, sb.PLANT_AMBIENT_C]
    alpha = plant[b, sb.PLANT_ALPHA]
    beta = plant[b, sb.PLANT_BETA]
    lagging = plant[b, sb.PLANT_LAG_S] > 0
    gamma = plant[b, sb.PLANT_GAMMA]
    one_minus_gamma = plant[b, sb.PLANT_ONE_MINUS_GAMMA]
    noise_C = plant[b, sb.PLANT_NOISE_C]
    quant = plant[b, sb.PLANT_QUANT_C]
    start_s = mf[b, F_START_S]
    record = tab_T.shape[1] > 0
    kind = wi[b, w, WI_KIND]
    n = wi[b, w, WI_REF_LEN]
    end_s = wf[b, w, WF_DURATION_S] - TOL_S
    # The wire's state, in locals for the period.
    y = wf[b, w, WF_T] - amb
    T = wf[b, w, WF_T]
    lagged = wf[b, w, WF_LAGGED]
    reading = wf[b, w, WF_READING]
    held_meas = wf[b, w, WF_HELD_MEAS]
    held_true = wf[b, w, WF_HELD_TRUE]
    target = wf[b, w, WF_TARGET]
    start_value = wf[b, w, WF_START_VALUE]
    prev_meas = wf[b, w, WF_PREV_MEAS]
    up = wf[b, w, WF_UP] != 0.0
    sum_meas = wf[b, w, WF_SUM_MEAS]
    sum_true = wf[b, w, WF_SUM_TRUE]
    sum_strain = wf[b, w, WF_SUM_STRAIN]
    count_rows = wf[b, w, WF_COUNT]
    max_T = wf[b, w, WF_MAX_T]
    in_window = wi[b, w, WI_ON_IN_WINDOW]
    hit = wi[b, w, WI_HIT] != 0
    seen = wi[b, w, WI_SEEN] != 0
    reached_steps = wi[b, w, WI_REACHED_STEPS]
    # The held row's encoder strain (Eqs. 1, 2), evaluated when a counted row first reads it
    # after a conversion (stale), and only when its encoder count changed.
    stale = wi[b, w, WI_STRAIN_STALE] != 0
    strain_model = wf[b, w, WF_HELD_STRAIN_MODEL]
    strain_meas = wf[b, w, WF_HELD_STRAIN_MEAS]
    strain_meas_of = wf[b, w, WF_STRAIN_MEAS_OF]
    sigma = load[b, sb.LOAD_SIGMA]
    # The true wire's history (sim.hysteresis_jit.tick, as sim.rig.advance runs it).
    xi, xi_S, xi_A0, xi_M0 = wf[b, w, WF_XI], wf[b, w, WF_XI_S], wf[b, w, WF_XI_A0], wf[b, w, WF_XI_M0]
    eps = wf[b, w, WF_EPS]
    held_eps = wf[b, w, WF_HELD_EPS]
    heat_mark, cool_mark = wf[b, w, WF_HEAT_MARK], wf[b, w, WF_COOL_MARK]
    # The model wire's history (backend.derived.model_strain): every row's reading, tick by tick.
    m_xi, m_xi_S, m_xi_A0, m_xi_M0 = (
        wf[b, w, WF_M_XI],
        wf[b, w, WF_M_XI_S],
        wf[b, w, WF_M_XI_A0],
        wf[b, w, WF_M_XI_M0],
    )
    m_heat_mark, m_cool_mark = wf[b, w, WF_M_HEAT_MARK], wf[b, w, WF_M_COOL_MARK]
    spring = load[b, hj.LOAD_SPRING] != 0.0
    model_w, true_w, load_b, enc_b = model_wire[b], true_wire[b], load[b], enc[b]
    # The reference's walk: sample i, and the time at which it moves on to i + 1.
    i = wi[b, w, WI_REF_IDX]
    T_ref = ref_T[b, w, i]
    next_i_t = _next_t(ref_t[b, w], i, n, 0.0)
    seg = wi[b, w, WI_SEGMENT]
    next_seg_t = _next_t(ref_t[b, w], seg, n, -TOL_S)
    k = mi[b, I_TICK]
    phase = k % conv  # k's place in the RTD's conversion cycle
    pos = k % win  # k's slot in the power window's ring
    noise_pos = mi[b, I_NOISE_POS]
    table_pos = mi[b, I_TABLE_POS]
    last = first + on_ticks
    for j in range(per):
        # The row the loop records at the start of tick k (headless.as_the_loop_reads).
        if phase == 0 and k > 0:
            held_meas = reading
            held_true = T
            held_eps = eps
            stale = True
        # The model wire at the row's reading (sim.hysteresis_jit.tick, as derived.model_strain
        # runs it): its strain, read only by a counted row.
        if kind != KIND_OFF:
            if spring:
                strain_model, m_xi, m_xi_S, m_xi_A0, m_xi_M0, m_heat_mark, m_cool_mark = hj.tick(
                    m_xi, m_xi_S, m_xi_A0, m_xi_M0, held_meas, load_b, model_w, m_heat_mark, m_cool_mark
                )
            else:
                m_xi, m_xi_S, m_xi_A0, m_xi_M0, m_heat_mark, m_cool_mark = hj.respond(
                    m_xi, m_xi_S, m_xi_A0, m_xi_M0, held_meas, sigma, model_w, m_heat_mark, m_cool_mark
                )
        # Its contribution to the figures (backend.metrics.compute).
        if kind == KIND_OFF:
            max_T = max(max_T, held_true)
        else:
            t_traj = k * dt - start_s
            if started and t_traj >= -TOL_S and t_traj < end_s:
                # Sampled.reference_at(t + 1e-9), walking forward: t only grows.
                t_look = max(t_traj, 0.0) + TOL_S
                while next_i_t <= t_look:
                    i += 1
                    T_ref = ref_T[b, w, i]
                    next_i_t = _next_t(ref_t[b, w], i, n, 0.0)
                max_T = max(max_T, held_true)
                if kind == KIND_STEPS:
                    new_step = not seen
                    while t_traj >= next_seg_t:
                        seg += 1
                        next_seg_t = _next_t(ref_t[b, w], seg, n, -TOL_S)
                        new_step = True
                    if new_step:
                        # A new step: its set-point, and the direction from the row before it.
                        start_value = prev_meas if seen else held_meas
                        target = ref_T[b, w, seg]
                        up = target >= start_value
                        hit = False
                elif not seen:
                    target = T_ref  # the first value, reached from below
                    up = True
                seen = True
                prev_meas = held_meas
                if not hit and ((held_meas >= target) if up else (held_meas <= target)):
                    hit = True
                    reached_steps += 1
                if hit:
                    d = held_meas - T_ref
                    sum_meas += d * d
                    d = held_true - T_ref
                    sum_true += d * d
                    if not spring:
                        strain_model = hj.strain(m_xi, m_xi_S, sigma, model_w)
                    if stale:
                        stale = False
                        counts = sb.encoder_counts(held_eps, true_w, enc_b)
                        if counts != strain_meas_of:
                            strain_meas_of = counts
                            strain_meas = sb.measured_strain(counts, enc_b, model_w)
                    d = strain_model - strain_meas
                    sum_strain += d * d
                    count_rows += 1.0
        # The plant over tick k (sim.rig.advance).
        on = j >= first and j < last
        in_window += (1 if on else 0) - ring[b, w, pos]
        ring[b, w, pos] = 1 if on else 0
        u = heat[b, in_window] if on else 0.0
        y = beta * u + alpha * y  # Eq. 8 over a tick
        T = y + amb
        lagged = one_minus_gamma * T + gamma * lagged if lagging else T
        # The true wire over the tick; its strain is read only at a conversion's tick.
        if spring:
            eps, xi, xi_S, xi_A0, xi_M0, heat_mark, cool_mark = hj.tick(
                xi, xi_S, xi_A0, xi_M0, T, load_b, true_w, heat_mark, cool_mark
            )
        else:
            xi, xi_S, xi_A0, xi_M0, heat_mark, cool_mark = hj.respond(
                xi, xi_S, xi_A0, xi_M0, T, sigma, true_w, heat_mark, cool_mark
            )
            if phase == conv - 1:
                eps = hj.strain(xi, xi_S, sigma, true_w)
        if phase == conv - 1:
            raw = lagged + noise_C * noise[g, noise_pos, w]
            if quant > 0.0:
                raw = np.rint(raw / quant) * quant
            reading = raw
            noise_pos += 1
        if record:
            tab_T[g, table_pos, w] = T
            tab_read[g, table_pos, w] = reading
            tab_sw[g, table_pos, w] = 1 if on else 0
        table_pos += 1
        k += 1
        phase = 0 if phase == conv - 1 else phase + 1
        pos = 0 if pos == win - 1 else pos + 1
    wf[b, w, WF_T] = T
    wf[b, w, WF_XI], wf[b, w, WF_XI_S], wf[b, w, WF_XI_A0], wf[b, w, WF_XI_M0] = xi, xi_S, xi_A0, xi_M0
    wf[b, w, WF_EPS] = eps
    wf[b, w, WF_HELD_EPS] = held_eps
    wf[b, w, WF_HEAT_MARK], wf[b, w, WF_COOL_MARK] = heat_mark, cool_mark
    wf[b, w, WF_LAGGED] = lagged
    wf[b, w, WF_READING] = reading
    wf[b, w, WF_HELD_MEAS] = held_meas
    wf[b, w, WF_HELD_TRUE] = held_true
    wf[b, w, WF_TARGET] = target
    wf[b, w, WF_START_VALUE] = start_value
    wf[b, w, WF_PREV_MEAS] = prev_meas
    wf[b, w, WF_UP] = 1.0 if up else 0.0
    wf[b, w, WF_SUM_MEAS] = sum_meas
    wf[b, w, WF_SUM_TRUE] = sum_true
    wf[b, w, WF_SUM_STRAIN] = sum_strain
    wf[b, w, WF_COUNT] = count_rows
    wf[b, w, WF_MAX_T] = max_T
    wi[b, w, WI_ON_IN_WINDOW] = in_window
    wi[b, w, WI_HIT] = 1 if hit else 0
    wi[b, w, WI_SEEN] = 1 if seen else 0
    wi[b, w, WI_REACHED_STEPS] = reached_steps
    wi[b, w, WI_REF_IDX] = i
    wi[b, w, WI_SEGMENT] = seg
    wi[b, w, WI_ON_TICKS] += on_ticks
    wi[b, w, WI_STRAIN_STALE] = 1 if stale else 0
    wf[b, w, WF_HELD_STRAIN_MODEL] = strain_model
    wf[b, w, WF_M_XI], wf[b, w, WF_M_XI_S], wf[b, w, WF_M_XI_A0], wf[b, w, WF_M_XI_M0] = (
        m_xi,
        m_xi_S,
        m_xi_A0,
        m_xi_M0,
    )
    wf[b, w, WF_M_HEAT_MARK], wf[b, w, WF_M_COOL_MARK] = m_heat_mark, m_cool_mark
    wf[b, w, WF_HELD_STRAIN_MEAS] = strain_meas
    wf[b, w, WF_STRAIN_MEAS_OF] = strain_meas_of
