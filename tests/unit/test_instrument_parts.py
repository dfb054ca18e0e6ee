"""The instrument's parts in-process with the sim driver: per-wire programs end
to end, a listener that raises, gain changes, storage faults (no HTTP server)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smalab.backend.errors import Conflict, Invalid
from smalab.backend.instrument import Instrument, Notification, Telemetry, WireProgram
from smalab.backend.loop import messages as m
from smalab.backend.settings import Settings
from smalab.backend.storage import runfile
from smalab.backend.storage import space as space_mod
from smalab.backend.storage.errors import StorageError

STEPS = {"kind": "steps", "steps": [{"T_C": 35, "hold_s": 60}]}
RAMP = {"kind": "table", "t_s": [0, 10, 24], "values": [30, 30, 38], "sample_s": 2}
WAIT_S = 240.0  # generous: a busy machine slows the loop's wall clock, not the figures


@pytest.fixture
def inst(tmp_path: Path) -> Iterator[Instrument]:
    settings = Settings(storage_dir=tmp_path / "data", sim_speed=10.0, n_wires=2, realtime=False,
                        watchdog_ms=1000.0)  # fmt: skip
    i = Instrument(settings)
    i.start()
    try:
        yield i
    finally:
        i.close()


class Collector:
    def __init__(self) -> None:
        self.rows: list[Any] = []
        self.events: list[m.Event] = []

    def __call__(self, note: Notification) -> None:
        if isinstance(note, Telemetry):
            self.rows.append(note.rows)
        else:
            self.events.append(note)


def _raises(note: Notification) -> None:
    raise RuntimeError("a broken listener")


def test_a_two_wire_run_has_each_wires_program_file_columns_and_figures(inst: Instrument) -> None:
    a = inst.add_trajectory(STEPS)[0]
    b = inst.add_trajectory(RAMP)[0]
    seen = Collector()
    inst.subscribe(_raises)  # subscribed first: it must cost the others nothing
    inst.subscribe(seen)
    run = inst.create_run(None, wires=[WireProgram(0, a.id, "paper"), WireProgram(1, b.id, "model")], seed=1)
    done = inst.wait_run(run.id, WAIT_S)
    assert done.state == "complete", done.reason
    assert done.wires is not None and [p["controller"] for p in done.wires] == ["paper", "model"]
    assert done.metrics is not None and [mt["kind"] for mt in done.metrics] == ["steps", "table"]
    assert all(mt["rms_temperature_error_C"] is not None for mt in done.metrics), done.metrics
    attrs, cols, events = runfile.read(Path(done.path))
    assert cols["T_meas_C"].shape[1] == 2
    ref = cols["T_ref_C"]
    assert np.nanmax(ref[:, 0]) == 35.0 and np.nanmax(ref[:, 1]) > 36.5  # each wire its own reference
    progs = json.loads(attrs["programs"])
    assert [p["trajectory"]["kind"] for p in progs] == ["steps", "table"]
    # every recorded row reached the listener after the raising one, and no row is missing from the file
    got = np.concatenate(seen.rows)
    mine = got[got["run_id"] == run.id]
    assert len(mine) == len(cols["tick"]) and np.array_equal(mine["tick"], cols["tick"])
    assert np.all(np.diff(cols["tick"].astype(np.int64)) == 1)
    assert any(isinstance(e, m.RunEnded) and e.run_id == run.id for e in seen.events)
    header = inst.run_table(done).header()
    assert "T_ref_C_1" in header and "T_meas_C_1" in header and "strain_model_1" in header


def test_a_wire_held_off_has_no_reference_and_the_calibration_run_is_ordinary(inst: Instrument) -> None:
    a = inst.add_trajectory(STEPS)[0]
    run = inst.create_run(None, wires=[WireProgram(0, a.id, "model")], seed=2)
    done = inst.wait_run(run.id, WAIT_S)
    assert done.state == "complete", done.reason
    assert done.wires is not None and done.wires[1]["controller"] == "off"
    assert done.metrics is not None and done.metrics[1]["kind"] == "off"
    assert done.metrics[1]["rms_temperature_error_C"] is None
    _, cols, _ = runfile.read(Path(done.path))
    assert np.isnan(cols["T_ref_C"][:, 1]).all() and not cols["switch"][:, 1].any()
    with pytest.raises(Invalid, match="held off"):
        inst.create_run(None, wires=[WireProgram(1, None)])
    with pytest.raises(Invalid, match="wire 5"):
        inst.create_run(None, wires=[WireProgram(5, a.id)])
    before = len(inst.index.trajectories())
    job = inst.start_thermal_calibration([20.0], idle_s=2.0, hold_s=10.0, cool_s=10.0)
    assert len(inst.index.trajectories()) == before  # the plan is the run's own, not a user trajectory
    assert (
        job.wires is not None and job.wires[0]["kind"] == "open_loop" and job.wires[1]["controller"] == "off"
    )
    inst.stop_run(job.id)
    assert inst.wait_run(job.id, WAIT_S).state == "stopped"


def test_every_gain_change_is_in_the_file_and_the_last_is_in_force(inst: Instrument) -> None:
    long = inst.add_trajectory({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 600}]})[0]
    run = inst.create_run(long.id, "paper", seed=3)
    kps = [50.0 + k * 0.01 for k in range(300)]
    for kp in kps:
        inst.update_gains({"kp": kp}, None)
    inst.update_gains(None, {"lead_s": 0.3})  # a partial update keeps the other part's change
    assert inst.paper_gains.kp == kps[-1] and inst.model_gains.lead_s == 0.3
    deadline = 200
    while inst.gains.applied != inst.gains.requested and deadline:
        inst.wait_run(run.id, 0.1)
        deadline -= 1
    assert inst.gains.applied == inst.gains.requested
    inst.stop_run(run.id)
    done = inst.wait_run(run.id, WAIT_S)
    _, _, events = runfile.read(Path(done.path))
    changes = [e for e in events if e["kind"] == "gains_changed"]
    assert [round(c["paper"]["kp"], 6) for c in changes[:-1]] == [round(k, 6) for k in kps]
    assert all(c["applied_tick"] >= 0 and c["requested_wall_s"] > 0 for c in changes)
    assert not changes[-1]["superseded"] and changes[-1]["model"]["lead_s"] == 0.3


def test_a_storage_error_ends_the_run_tripped_with_outputs_off(
    inst: Instrument, monkeypatch: pytest.MonkeyPatch
) -> None:
    long = inst.add_trajectory({"kind": "steps", "steps": [{"T_C": 35, "hold_s": 600}]})[0]

    def broken(self: runfile.RunWriter) -> None:
        raise StorageError(f"{self.path}: [Errno 5] Input/output error")

    monkeypatch.setattr(runfile.RunWriter, "flush", broken)
    run = inst.create_run(long.id, "paper", seed=4)
    done = inst.wait_run(run.id, WAIT_S)
    assert done.state == "tripped" and "Input/output error" in (done.reason or "")
    h = inst.health()
    assert h["safety"]["tripped"] and "Input/output error" in h["safety"]["reason"]
    assert inst.pump.alive  # the pump carries on
    inst.reset()


def test_a_run_is_refused_when_storage_is_nearly_full(
    inst: Instrument, monkeypatch: pytest.MonkeyPatch
) -> None:
    a = inst.add_trajectory(STEPS)[0]
    monkeypatch.setattr(space_mod, "free_bytes", lambda path: 10_000_000)
    with pytest.raises(Conflict, match=r"10\.0 MB free"):
        inst.create_run(a.id)
    assert inst.index.runs() == [] and not math.isnan(inst.max_width_ms)
