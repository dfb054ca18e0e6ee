"""The batch simulator's packed state (`PackedBatch`): every member in flat arrays, its noise, its steps."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from smalab.backend import batch_slots as slots
from smalab.backend.batch_loop import run_group
from smalab.backend.batch_members import Member, check_member
from smalab.backend.batch_vectors import Array, knowledge_arrays, rig_arrays, wire_vector
from smalab.backend.control import batch as cb
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.control.schedule import period_ticks
from smalab.sim import batch as sb
from smalab.sim import hysteresis
from smalab.sim.rig import window_ticks


class PackedBatch:
    """The packed arrays of a batch and its noise generators."""

    def __init__(self, members: Sequence[Member], tables: bool, chunk_periods: int) -> None:
        for m in members:
            check_member(m)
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
        packed = rig_arrays(rig)
        self.plant[b] = packed.plant
        self.heat[b, : len(packed.heat)] = packed.heat
        self.true_wire[b] = packed.true_wire
        self.model_wire[b] = wire_vector(setup.model_wire)
        self.load[b] = packed.load
        self.enc[b] = packed.enc
        self.know[b], self.rise_x[b], self.rise_C[b] = knowledge_arrays(know)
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
