"""`smalab simulate --h5`, `smalab export` and `smalab plot` on real files (issue 15 §3):
the Dataset load_run gives, netCDF/CSV/parquet that read back with their units and the
run's attributes, figures as SVG/PDF/PNG with the events marked, a clear word when pyarrow
is missing, and files of the older layout."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import xarray as xr

import smalab
from smalab.backend import export, plots
from smalab.backend.cli import main
from smalab.backend.storage import runfile
from tests.unit.test_run_files import finished, old_layout

STEPS = {"kind": "steps", "name": "two steps", "steps": [{"T_C": 45, "hold_s": 8}, {"T_C": 35, "hold_s": 4}]}


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("sim")
    traj = folder / "steps.json"
    traj.write_text(json.dumps(STEPS))
    out = folder / "sim.h5"
    args = ["simulate", str(traj), "--h5", str(out), "--meta", "sample=W3", "--meta", "humidity_pct=40"]
    code = main([*args, "--tag", "demo"])
    assert code == 0
    return out


def test_simulate_writes_a_run_file_load_run_reads(simulated: Path) -> None:
    ds = smalab.load_run(simulated)
    assert ds.sizes["time"] == 6000 and ds.sizes["wire"] == 1  # 12 s of 2 ms ticks
    assert ds["time"].attrs["units"] == "s" and ds["T_meas_C"].attrs["units"] == "degC"
    assert {"strain_model", "strain_measured", "stress_MPa", "stress_sd_MPa"} <= set(ds.data_vars)
    assert export.metadata(ds) == {"sample": "W3", "extra": {"humidity_pct": "40"}, "tags": ["demo"]}
    assert len(ds.attrs["uuid"]) == 36 and json.loads(ds.attrs["versions"])["smalab"] == smalab.__version__
    assert float(ds["T_ref_C"].isel(wire=0).sel(time=2.0, method="nearest")) == 45.0


def test_a_bad_meta_option_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    traj = tmp_path / "steps.json"
    traj.write_text(json.dumps(STEPS))
    assert main(["simulate", str(traj), "--meta", "sample"]) == 2
    assert "--meta 'sample': give it as KEY=VALUE" in capsys.readouterr().err


def test_export_netcdf_csv_and_parquet_read_back(simulated: Path, tmp_path: Path) -> None:
    ds = smalab.load_run(simulated)
    for fmt in export.FORMATS:
        out = tmp_path / f"run{export.SUFFIX[fmt]}"
        assert main(["export", str(simulated), "--to", fmt, "--out", str(out)]) == 0
    nc = xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf")
    np.testing.assert_array_equal(nc["T_meas_C"].values, ds["T_meas_C"].values)
    assert nc["stress_MPa"].attrs["units"] == "MPa" and nc.attrs["uuid"] == ds.attrs["uuid"]
    csv = pd.read_csv(tmp_path / "run.csv")
    assert list(csv.columns[:4]) == ["t_s", "t_traj_s", "T_ref_C", "T_meas_C"] and len(csv) == 6000
    np.testing.assert_allclose(csv["T_meas_C"].to_numpy(), ds["T_meas_C"].values[:, 0])
    table = pq.read_table(tmp_path / "run.parquet")
    assert table.num_rows == 6000 and "strain_measured" in table.column_names
    meta = table.schema.metadata
    assert json.loads(meta[b"smalab"])["uuid"] == ds.attrs["uuid"]
    assert json.loads(meta[b"smalab.units"])["T_meas_C"] == "degC"


def test_export_by_id_from_a_storage_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    finished(tmp_path / "data" / "runs" / "run-000001.h5")
    out = tmp_path / "one.nc"
    assert (
        main(["export", "1", "--storage", str(tmp_path / "data"), "--to", "netcdf", "--out", str(out)]) == 0
    )
    assert xr.open_dataset(out, engine="h5netcdf").sizes["wire"] == 2
    assert main(["export", "7", "--storage", str(tmp_path / "data"), "--to", "csv"]) == 2
    assert "run 7: not in" in capsys.readouterr().err


def test_parquet_without_pyarrow_says_what_to_install(simulated: Path, tmp_path: Path) -> None:
    argv = ["export", str(simulated), "--to", "parquet", "--out", str(tmp_path / "x.parquet")]
    code = (
        "import sys; sys.modules['pyarrow'] = None; sys.modules['pyarrow.parquet'] = None\n"
        f"from smalab.backend.cli import main\nsys.exit(main({argv!r}))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "parquet needs pyarrow" in p.stderr and "smalab[parquet]" in p.stderr
    assert not (tmp_path / "x.parquet").exists()


def test_plot_writes_svg_pdf_and_png_with_the_events_marked(tmp_path: Path) -> None:
    path = finished(tmp_path / "run-000001.h5", event={"kind": "tripped", "tick": 1500, "reason": "test"})
    heads = {"svg": b"<?xml", "pdf": b"%PDF", "png": b"\x89PNG"}
    for fmt, head in heads.items():
        out = tmp_path / f"fig.{fmt}"
        assert main(["plot", str(path), "--out", str(out)]) == 0
        assert out.read_bytes()[:4] == head[:4]
    svg = (tmp_path / "fig.svg").read_text()
    assert "tripped" in svg and "temperature, °C" in svg and "stress, MPa" in svg
    assert main(["plot", str(path), "--out", str(tmp_path / "fig.jpg")]) == 2


def test_the_figure_has_the_four_panels_and_no_pyplot(simulated: Path) -> None:
    fig = plots.run_figure(smalab.load_run(simulated))
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["temperature, °C", "pulse width, ms", "strain", "stress, MPa"]
    assert "matplotlib.pyplot" not in sys.modules  # neither the figures nor the export import it


def test_an_old_layout_file_loads_exports_and_plots(tmp_path: Path) -> None:
    path = old_layout(tmp_path / "run-000001.h5")
    ds = smalab.load_run(path)
    assert "wall_s" not in ds.coords and "stress_MPa" not in ds  # older files have neither
    assert [json.loads(str(e))["kind"] for e in ds["events"].values] == ["run_started", "truncated"]
    assert main(["export", str(path), "--to", "netcdf", "--out", str(tmp_path / "old.nc")]) == 0
    assert main(["plot", str(path), "--out", str(tmp_path / "old.svg")]) == 0
    assert "no stress column" in (tmp_path / "old.svg").read_text()


def test_a_snapshot_of_a_running_file_loads(tmp_path: Path) -> None:
    """A file still being written (SWMR) reads as far as it was flushed."""
    from tests.unit.test_run_files import attrs, rows

    path = tmp_path / "run-000001.h5"
    w = runfile.RunWriter(path, 2, attrs(), 0, 0.002, min_free_mb=0)
    w.append(rows(1000))
    w.flush()
    ds = smalab.load_run(path)
    assert ds.sizes["time"] == 1000
    w.close({"state": "complete"})
