"""Parameter studies (backend.sweep, `smalab sweep`), locally and on a real Dask LocalCluster."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from smalab.backend import sweep
from smalab.backend.cli import main
from smalab.backend.sweep_runners import DaskRunner, LocalRunner

ROOT = Path(__file__).resolve().parents[2]
STUDY = """\
name = "test study"
controller = "paper"
trajectories = ["steps.json", "poly.json"]
seeds = [0, 1]
period_ms = [200]
plant_draws = 2
tables = true

[[gains]]
name = "paper"

[[gains]]
name = "stiffer"
kp = 80.0
"""


def _study(tmp_path: Path, text: str = STUDY) -> Path:
    # Short trajectories keep it quick: two steps (60 s, 20 s) and the 6th-order polynomial.
    (tmp_path / "steps.json").write_text(
        '{"kind": "steps", "steps": [{"T_C": 35, "hold_s": 60}, {"T_C": 38, "hold_s": 20}]}'
    )
    shutil.copy(ROOT / "examples" / "poly6_heating.json", tmp_path / "poly.json")
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def test_a_study_runs_every_combination_and_writes_its_outputs(tmp_path: Path) -> None:
    path = _study(tmp_path)
    out, h5, fig = tmp_path / "out.csv", tmp_path / "tables.h5", tmp_path / "summary.png"
    assert main(["sweep", str(path), "-o", str(out), "--hdf5", str(h5), "--figure", str(fig), "--quiet"]) == 0
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 2 * 2 * 2  # gains x trajectories x seeds x draws
    assert {r["gains"] for r in rows} == {"paper", "stiffer"}
    assert all(float(r["rms_temperature_error_C"]) > 0 for r in rows)
    assert {r["gain_kp"] for r in rows if r["gains"] == "stiffer"} == {"80.0"}
    import h5py

    with h5py.File(h5) as f:
        assert len(f) == 16 and "T_meas_C" in f["run_000000"]
    assert fig.stat().st_size > 10_000
    parquet = tmp_path / "out.parquet"
    assert main(["sweep", str(path), "-o", str(parquet), "--quiet"]) == 0
    import pyarrow.parquet as pq

    assert pq.read_table(parquet).num_rows == 16


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("seeds = [0, 1]", None),
        ('seeds = "many"', "line 5, seeds: Input should be a valid list"),
        ("period_ms = [200]\nbogus = 1", "line 6, bogus: Extra inputs are not permitted"),
        ("period_ms = [1]", "line 5, period_ms: period_ms 1 is outside 20..1000 ms"),
        ("period_ms = [10]", "line 5, period_ms: period_ms 10 is outside 20..1000 ms"),
        ("period_ms = [25]", "line 5, period_ms: period_ms 25 is not a whole number of the loop's 2 ms"),
    ],
)
def test_a_bad_study_file_names_its_line_and_field(tmp_path: Path, change: str, message: str | None) -> None:
    key = change.split(" ", 1)[0]
    lines = [ln for ln in STUDY.splitlines() if not ln.startswith(key + " ")]
    text = "\n".join(lines[:4] + [change] + lines[4:]) + "\n"
    path = _study(tmp_path, text)
    if message is None:
        sweep.load_study(path)
        return
    with pytest.raises(sweep.StudyError, match=message.replace("[", r"\[")):
        sweep.load_study(path)


def test_a_gain_the_controller_does_not_have_is_refused(tmp_path: Path) -> None:
    path = _study(tmp_path, STUDY.replace("kp = 80.0", "lead_s = 0.5"))
    with pytest.raises(sweep.StudyError, match="lead_s not a gain of the paper controller"):
        sweep.load_study(path)


def test_a_local_cluster_of_two_workers_gives_the_local_results(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    study = sweep.load_study(_study(tmp_path, STUDY.replace("tables = true", "tables = false")))
    local = sweep.rows(study, sweep.run_study(study, LocalRunner()))
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        assert len(client.scheduler_info()["workers"]) == 2
        remote = sweep.rows(study, sweep.run_study(study, DaskRunner(client, chunk=3)))
    assert remote == local


def test_a_port_that_does_not_speak_dask_is_refused_in_words() -> None:
    """A listener that accepts and never answers (a web server, say): Client waited for
    the handshake for good, so a tune job hung and blocked every later one."""
    import socket
    import threading

    from smalab.backend.sweep_runners import runner_for

    server = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []
    threading.Thread(target=lambda: accepted.append(server.accept()[0]), daemon=True).start()
    try:
        with pytest.raises(ValueError, match=r"does not speak Dask"):
            runner_for(f"tcp://127.0.0.1:{server.getsockname()[1]}")
    finally:
        for conn in accepted:
            conn.close()
        server.close()


def test_the_summary_keeps_each_period_apart() -> None:
    """Two periods of the same gains and trajectory are two series of the figure, not one spread."""
    f = sweep.parse_study(STUDY.replace("period_ms = [200]", "period_ms = [20, 200]"))
    study = sweep.Study(f, Path("study.toml"), (), ())
    table = [
        {"gains": g, "trajectory": "poly", "period_ms": p, "rms_temperature_error_C": rms}
        for g, p, rms in [("paper", 20, 0.1), ("paper", 20, 0.3), ("paper", 200, 0.5), ("stiffer", 200, 0.7)]
    ]
    bars = {b.label: b for b in sweep.summary_bars(study, table)}
    assert set(bars) == {"poly, 20 ms", "poly, 200 ms"}
    assert bars["poly, 20 ms"].median_C[0] == pytest.approx(0.2)
    assert bars["poly, 20 ms"].below_C[0] == pytest.approx(0.1)
    assert bars["poly, 200 ms"].median_C == pytest.approx([0.5, 0.7])
    one = sweep.Study(sweep.parse_study(STUDY), Path("study.toml"), (), ())
    assert [b.label for b in sweep.summary_bars(one, table[2:])] == ["poly"]  # one period: no suffix
