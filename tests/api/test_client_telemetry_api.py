"""`smalab.client.Lab.telemetry(run_id=...)` against a real `smalab serve`: only that run's
messages, ending when it ends (at once for a run already over, after the one ahead for a
queued run); and docs/api.md's plain-HTTP polling loop, run as written, on a planned run."""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from smalab.client import FINAL_STATES, Lab, LabError
from tests.server import Server

pytestmark = pytest.mark.timeout(600)  # a real server; the machine may be busy

SHORT = {"kind": "steps", "name": "short", "steps": [{"T_C": 45, "hold_s": 6}]}
AHEAD = {"kind": "steps", "name": "ahead", "steps": [{"T_C": 40, "hold_s": 100}]}  # 5 s wall at 20x
# The planned controller plans a polynomial (a step sequence is left to `model`): a few s of CPU.
PLANNED = {"kind": "polynomial", "name": "ramp 30-45", "coefficients": [30.0, 0.6], "duration_s": 25.0}
API_MD = Path(__file__).resolve().parents[2] / "docs" / "api.md"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("client"), speed=20.0) as srv:
        yield srv


def collect(lab: Lab, rid: int, limit_s: float) -> tuple[list[dict[str, Any]], float]:
    """Every message `lab.telemetry(run_id=rid)` yields and how long it took; fails (rather
    than hangs) if it has not ended within `limit_s`."""
    out: list[dict[str, Any]] = []
    t0 = time.monotonic()
    for message in lab.telemetry(run_id=rid, timeout_s=30):
        out.append(message)
        if time.monotonic() - t0 > limit_s:
            pytest.fail(f"telemetry(run_id={rid}) still going after {limit_s} s: {len(out)} messages")
    return out, time.monotonic() - t0


def test_a_run_already_over_ends_its_telemetry_at_once(server: Server) -> None:
    rid = server.start_run(server.upload(SHORT)["id"])["id"]
    assert server.wait_run(rid, 120)["state"] == "complete"
    with Lab(server.url) as lab:
        seen, took_s = collect(lab, rid, limit_s=10)
        assert [m["type"] for m in seen] == ["status"] and took_s < 5, (took_s, seen[:3])
        nothing = lab.telemetry(run_id=999999, timeout_s=10)
        try:
            assert next(nothing)["type"] == "status"
            with pytest.raises(LabError) as missing:  # then no such run
                next(nothing)
        finally:
            nothing.close()
        assert missing.value.status == 404


def test_a_queued_run_s_telemetry_is_its_own_and_ends_with_it(server: Server) -> None:
    with Lab(server.url) as lab:
        ahead = lab.start_run(lab.upload_trajectory(AHEAD)["id"])
        queued = lab.start_run(lab.upload_trajectory(SHORT)["id"])
        assert queued["state"] == "queued", queued
        seen, _ = collect(lab, queued["id"], limit_s=120)
        assert lab.run(ahead["id"])["state"] in FINAL_STATES
        # its record says so once its figures are made, a moment after its run_ended
        assert lab.wait(queued["id"], timeout_s=60)["state"] == "complete"
    assert seen[0]["type"] == "status"
    batches = [m for m in seen if m["type"] == "telemetry"]
    events = [m for m in seen if m["type"] == "run_event"]
    assert batches and all(set(b["run_id"]) == {queued["id"]} for b in batches)
    assert all(len(b["t_traj_s"]) == len(b["tick"]) == len(b["T_meas_C"][0]) for b in batches)
    ticks = sum(len(b["tick"]) for b in batches)
    assert ticks > 1000, ticks  # 6 s of 2 ms ticks, less what the first batch may have missed
    assert all(e["run_id"] == queued["id"] for e in events), events
    assert events[0]["kind"] == "run_started" and events[-1]["kind"] == "run_ended"
    assert seen[-1] is events[-1]
    t_run = [t for b in batches for t in b["t_traj_s"] if t is not None]
    assert 0.0 <= t_run[0] < 1.0 and 5.0 < t_run[-1] <= 6.5, (t_run[0], t_run[-1])  # the run's clock, s


def test_the_docs_plain_http_loop_waits_out_a_planned_run(
    server: Server, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """docs/api.md "Scripting it", as written but for the server's URL, a polynomial and the
    `planned` controller: its loop must wait through `planning` to the run's end."""
    text = API_MD.read_text()
    block = re.search(r"Or with plain HTTP.*?```python\n(.*?)```", text, re.S)
    assert block is not None
    code = block.group(1)
    for old, new in (
        ('"http://127.0.0.1:8000"', repr(server.url)),
        ('{"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]}', repr(PLANNED)),
        ('"controller": "paper"', '"controller": "planned"'),
    ):
        assert code.count(old) == 1, old
        code = code.replace(old, new)
    monkeypatch.chdir(tmp_path)
    names: dict[str, Any] = {}
    exec(compile(code, str(API_MD), "exec"), names)  # the docs' own example
    run = names["run"]
    assert run["controller"] == "planned" and run["state"] == "complete", run["state"]
    assert run["plan"]["phase"] == "made" and run["metrics"]
    assert (tmp_path / "run.csv").read_text().startswith("t_s,t_traj_s,")
    assert os.path.getsize(tmp_path / "run.csv") > 1000
