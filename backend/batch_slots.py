"""The batch simulator's state layout: the slots of its flat arrays.

`backend.batch_state` packs each member into rows of these arrays (member ints and
floats, wire ints and floats), `backend.batch_loop` and `backend.batch_wire`
run them; these constants name the columns so that the three agree.
"""

from __future__ import annotations

# Member ints.
I_WIRES, I_PERIOD_TICKS, I_PREHEAT, I_TICK, I_PERIODS, I_STATUS, I_PREHEATING, I_STARTED = range(8)
I_CHUNK_END, I_NOISE_POS, I_TABLE_POS = 8, 9, 10
I_SLOTS = 11
# Member floats.
F_PERIOD_S, F_SETTLE_LEFT, F_START_S, F_DURATION_S, F_PREHEAT_MAX_S = range(5)
F_SLOTS = 5
# Wire ints.
WI_CONTROLLER, WI_KIND, WI_REF_LEN, WI_REACHED, WI_ON_IN_WINDOW, WI_SEGMENT, WI_HIT = range(7)
WI_SEEN, WI_REACHED_STEPS, WI_REF_IDX, WI_ON_TICKS, WI_STRAIN_STALE = 7, 8, 9, 10, 11
WI_SLOTS = 12
# Wire floats.
WF_T, WF_LAGGED, WF_READING, WF_DURATION_S = range(4)
WF_HELD_MEAS, WF_HELD_TRUE, WF_HELD_STRAIN_MODEL, WF_HELD_STRAIN_MEAS = range(4, 8)
WF_TARGET, WF_START_VALUE, WF_PREV_MEAS, WF_UP = range(8, 12)
WF_SUM_MEAS, WF_SUM_TRUE, WF_SUM_STRAIN, WF_COUNT, WF_MAX_T = range(12, 17)
# The encoder count the held measured strain was last evaluated at.
WF_STRAIN_MEAS_OF = 17
# The true wire's transformation history (sim.hysteresis_jit), its strain after the latest tick
# and the strain of the held row (the tick before the latest conversion).
WF_XI, WF_XI_S, WF_XI_A0, WF_XI_M0, WF_EPS, WF_HELD_EPS = range(18, 24)
# sim.hysteresis_jit.respond's exact shortcuts, kept from period to period (-inf / +inf: none).
WF_HEAT_MARK, WF_COOL_MARK = 24, 25
# The model wire's history (backend.derived.model_strain: the model wire through each row's
# reading, tick by tick, from STRAIGHT) and its shortcuts.
WF_M_XI, WF_M_XI_S, WF_M_XI_A0, WF_M_XI_M0, WF_M_HEAT_MARK, WF_M_COOL_MARK = range(26, 32)
WF_SLOTS = 32

CTRL_OFF, CTRL_PAPER, CTRL_MODEL = -1, 0, 1
KIND_OFF, KIND_STEPS, KIND_OTHER = 0, 1, 2
STATUS_RUNNING, STATUS_DONE, STATUS_PREHEAT_TIMEOUT = 0, 1, 2
TOL_S = 1e-9  # the tolerances of control.program, control.controllers and backend.metrics
