"""The calibration service: versions of the rig's calibration, the thermal
identification (an ordinary run: wire 0 runs the open-loop plan, every other
wire is held off), its fit when the run completes, and the constitutive fit
of a finished run. Fits run on their own threads, never on the pump's."""

from __future__ import annotations

import logging
import math
import shutil
import threading
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from smalab.backend.calibration.constitutive_fit import correct_lag
from smalab.backend.calibration.cooling_fit import cooling_record
from smalab.backend.calibration.experiment import (
    PlannedSegment,
    ThermalResult,
    feedforward_line,
    fit_constitutive_run,
    fit_thermal_run,
    operating_range,
    thermal_plan,
)
from smalab.backend.calibration.figures import constitutive_figure, thermal_figures
from smalab.backend.calibration.store import CalibrationStore, jsonable, plant_with_thermal, slug
from smalab.backend.calibration.thermal_fit import to_thermal_params
from smalab.backend.control.model import ModelGains
from smalab.backend.control.paper import PaperGains
from smalab.backend.errors import Conflict, Invalid, NotFound
from smalab.backend.instrument.programs import WireProgram
from smalab.backend.instrument.tables import RunTables
from smalab.backend.rigfile import RigSpec
from smalab.backend.settings import Settings
from smalab.backend.storage.index import Index
from smalab.backend.storage.index_rows import LIVE_STATES, RunRow
from smalab.sim.params import ThermalParams, WireParams

log = logging.getLogger("smalab")

CreateRun = Callable[[list[WireProgram], PaperGains, ModelGains, str, dict[str, Any]], RunRow]


class CalibrationService:
    def __init__(
        self,
        spec: RigSpec,
        settings: Settings,
        index: Index,
        tables: RunTables,
        storage: Path,
        max_width_ms: float,
    ) -> None:
        self.spec = spec
        self.settings = settings
        self.rig = spec.rig
        self.model_wire = spec.model_wire
        self.index = index
        self.run_table = tables.run_table
        self.max_width_ms = max_width_ms
        self.calibrations = CalibrationStore(storage / "calibrations" / slug(spec.name))
        self.calibration_version: int | None = None
        self.plant = spec.plant
        self.sensing_wire = spec.model_wire  # the wire force sensing inverts (a constitutive fit, if any)
        self.sensing_param_sd: dict[str, float] = {}
        self._lock = threading.Lock()
        self._calibrating = threading.Lock()
        self._use_calibration(self.calibrations.active)

    # -- versions ---------------------------------------------------------------
    def _use_calibration(self, version: int | None) -> None:
        """Make a calibration version (None: the rig file's values) the one the
        controllers' feed-forward and the force sensing use from the next run on."""
        base = self.spec.plant
        record = self.calibrations.get(version) if version is not None else None
        plant, wire, sds = base, self.spec.model_wire, {}
        if record is not None:
            th = record.get("thermal")
            if th is not None:
                plant = plant_with_thermal(base, th)
            con = record.get("constitutive")
            if con is not None:
                wire = WireParams(**con["wire"])
                sds = {k: float(v) for k, v in con["sd"].items() if v}
        with self._lock:
            self.calibration_version = version if record is not None else None
            self.plant, self.sensing_wire, self.sensing_param_sd = plant, wire, sds

    def activate_calibration(self, version: int | None) -> dict[str, Any] | None:
        if version is not None and self.calibrations.get(version) is None:
            raise NotFound(f"no calibration version {version}")
        self.calibrations.activate(version)
        self._use_calibration(version)
        return self.calibrations.get(version) if version is not None else None

    def _new_calibration(
        self, part: str, content: dict[str, Any], figures: Callable[[Path], list[str]]
    ) -> int:
        """A new version: this part refitted, the other parts carried over from the active one."""
        with self._calibrating:  # one at a time: each carries over the one before it
            return self._new_calibration_locked(part, content, figures)

    def _new_calibration_locked(
        self, part: str, content: dict[str, Any], figures: Callable[[Path], list[str]]
    ) -> int:
        active = self.calibrations.get(self.calibration_version) if self.calibration_version else None
        version, folder = self.calibrations.new_version()
        names = figures(folder)
        if active is not None and self.calibration_version is not None:  # the other part's figures too
            parent = self.calibrations.folder_for(self.calibration_version)
            for name in active.get("figures", []):
                if name not in names and (parent / name).exists():
                    shutil.copy2(parent / name, folder / name)
                    names.append(name)
        record: dict[str, Any] = {
            "rig": self.spec.name,
            "parent_version": self.calibration_version,
            "thermal": (active or {}).get("thermal"),
            "constitutive": (active or {}).get("constitutive"),
            "figures": sorted(names),
        }
        record[part] = content
        self.calibrations.write(version, record)
        self.activate_calibration(version)
        return version

    # -- the thermal identification ------------------------------------------------
    def start_thermal(
        self,
        widths_ms: list[float] | None,
        idle_s: float,
        hold_s: float,
        cool_s: float,
        latest: dict[str, Any],
        tripped: str | None,
        create_run: CreateRun,
    ) -> RunRow:
        """The identification of section 3.1 as one open-loop run on wire 0 (the
        others held off), fitted when it completes. The plan is the run's own
        program, not a user trajectory."""
        T_now = [t for t in latest.get("T_meas_C", []) if isinstance(t, float) and math.isfinite(t)]
        ambient = max([self.plant.ambient_C, *T_now])  # plan for the room as it is, never cooler
        try:
            plan = thermal_plan(
                current_A=self.rig.current_A,
                period_ms=self.settings.period_ms,
                tick_ms=self.rig.tick_s * 1000.0,
                ambient_C=ambient,
                max_temperature_C=self.settings.max_temperature_C,
                widths_ms=widths_ms,
                idle_s=idle_s,
                hold_s=hold_s,
                cool_s=cool_s,
                prior=self.plant.thermal,
                max_width_ms=self.max_width_ms,
            )
        except ValueError as exc:
            raise Invalid(str(exc)) from None
        if tripped is not None:
            raise Conflict(f"the rig is tripped ({tripped}); reset first")
        job = {"kind": "thermal", "state": "queued", "segments": jsonable(plan.segments), "version": None,
               "error": None}  # fmt: skip
        programs = [WireProgram(0, None, "paper", plan=plan.spec)]  # every other wire: held off
        return create_run(programs, PaperGains(), ModelGains(), "calibration_thermal", job)

    def run_finished(self, rid: int, state: str, reason: str | None) -> None:
        """A run ended: an identification run's job is fitted (complete) or ends with it."""
        run = self.index.run(rid)
        if run is None or run.purpose != "calibration_thermal" or run.job is None:
            return
        if state == "complete":
            self.index.update_run(rid, job={**run.job, "state": "fitting"})
            threading.Thread(target=self.fit_thermal_job, args=(rid,), daemon=True).start()
        else:
            self.index.update_run(rid, job={**run.job, "state": state, "error": reason or state})

    def recover(self, unfinished: list[RunRow]) -> None:
        """At start-up: jobs whose run a killed server left are incomplete; a fit it died in runs again."""
        for run in unfinished:
            if run.purpose == "calibration_thermal" and run.job is not None:
                self.index.update_run(
                    run.id, job={**run.job, "state": "incomplete", "error": "the server stopped"}
                )
        for run in self.index.runs():
            if run.purpose == "calibration_thermal" and run.job and run.job.get("state") == "fitting":
                threading.Thread(target=self.fit_thermal_job, args=(run.id,), daemon=True).start()

    def fit_thermal_job(self, rid: int) -> None:
        """Fit a finished identification run; the fit becomes the active calibration."""
        run = self.index.run(rid)
        assert run is not None and run.job is not None
        job = dict(run.job)
        try:
            table = self.run_table(run)
            plan = tuple(PlannedSegment(**seg) for seg in job["segments"])
            T = table.T_meas_C[:, 0]
            result = fit_thermal_run(
                table.t_traj_s,
                T,
                plan,
                R_ohm=self.plant.thermal.R_ohm,
                current_A=self.rig.current_A,
                period_ms=self.settings.period_ms,
                tick_s=self.rig.tick_s,
                configured_ambient_C=self.spec.plant.ambient_C,
                prior=self.plant.thermal,
            )
            fit = result.fit
            params = to_thermal_params(fit, self.plant.thermal)
            lo, hi = operating_range(self.model_wire, self.settings.max_temperature_C)
            ff_slope, ff_intercept = feedforward_line(params, fit.ambient_C, self.rig.current_A, lo, hi)
            content = thermal_content(rid, result, params, ff_slope, ff_intercept, lo, hi)
            prior = self.plant.thermal

            def figures(folder: Path) -> list[str]:
                ff = (ff_slope, ff_intercept)
                return thermal_figures(folder, result, plan, table.t_traj_s, T, params, prior, ff)

            version = self._new_calibration("thermal", jsonable(content), figures)
            job.update(state="done", version=version)
        except Exception as exc:  # a fit that fails says why; the run's data stays
            log.exception("thermal calibration of run %s failed", rid)
            job.update(state="failed", error=f"{type(exc).__name__}: {exc}")
        self.index.update_run(rid, job=job)

    # -- the constitutive fit ------------------------------------------------------------
    def calibrate_constitutive(self, rid: int) -> dict[str, Any]:
        """Fit Tanaka and Liang-Rogers to a finished run with an encoder (Fig. 7)."""
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        if run.state in LIVE_STATES:
            raise Conflict(f"run {rid} is {run.state}; fit it when it has finished")
        if run.state == "incomplete":
            raise Invalid(f"run {rid} is incomplete ({run.reason}): fit a run that ended as a run does")
        table = self.run_table(run)
        t, T, eps = table.t_s, table.T_meas_C[:, 0], table.strain_measured[:, 0]
        try:
            cmp = fit_constitutive_run(t, T, eps, self.rig.load, self.plant.sensor_lag_s, self.sensing_wire)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise Invalid(f"run {rid}: {exc}") from None
        best = cmp.tanaka if cmp.better == "tanaka" else cmp.liang_rogers
        cooling, wire, cooling_sd = cooling_record(
            t, T, eps, self.rig.load, self.plant.sensor_lag_s, best.wire, best.residual_rms
        )

        def law(fit: Any) -> dict[str, Any]:
            return {
                "residual_rms": fit.residual_rms,
                "aic": fit.aic,
                "params": {
                    k: {"value": p.value, "sd": p.sd, "fitted": p.fitted, "note": p.note}
                    for k, p in fit.params.items()
                },  # fmt: skip
            }

        content = {
            "source_run_id": rid,
            "better": cmp.better,
            "delta_aic": cmp.delta_aic,
            "summary": cmp.summary,
            "tanaka": law(cmp.tanaka),
            "liang_rogers": law(cmp.liang_rogers),
            "wire": asdict(wire),
            "sd": {k: p.sd for k, p in best.params.items() if p.fitted} | cooling_sd,
            "cooling": cooling,
        }
        T_fit = correct_lag(t, T, self.plant.sensor_lag_s)
        ok = np.isfinite(T_fit) & np.isfinite(eps)
        sigma = float(self.rig.load.sigma_MPa)

        def figures(folder: Path) -> list[str]:
            return constitutive_figure(folder, cmp, T_fit[ok], eps[ok], sigma)

        version = self._new_calibration("constitutive", jsonable(content), figures)
        record = self.calibrations.get(version)
        assert record is not None
        return record


def thermal_content(
    rid: int,
    result: ThermalResult,
    params: ThermalParams,
    ff_slope: float,
    ff_intercept: float,
    lo: float,
    hi: float,
) -> dict[str, Any]:
    """A thermal fit as the calibration record's `thermal` part."""
    fit = result.fit
    return {
        "source_run_id": rid,
        "params": {k: v for k, v in asdict(params).items() if k != "power_window_s"},
        "a2_sd_per_s": fit.a2_sd_per_s,
        "lag_s": fit.lag_s,
        "lag_sd_s": fit.lag_sd_s,
        "ambient_C": fit.ambient_C,
        "ambient_sd_C": fit.ambient_sd_C,
        "ambient_offset_C": fit.ambient_offset_C,
        # the feed-forward's line (the paper controller's dt_h): the chord over the operating range
        "eq13_slope_A2_per_C": ff_slope,
        "eq13_intercept_A2": ff_intercept,
        "eq13_range_C": [lo, hi],
        # the least-squares line through the plan's points (Fig. 12), with its sds
        "eq13_fit_slope_A2_per_C": fit.eq13_slope_A2_per_C,
        "eq13_slope_sd_A2_per_C": fit.eq13_slope_sd_A2_per_C,
        "eq13_fit_intercept_A2": fit.eq13_intercept_A2,
        "eq13_intercept_sd_A2": fit.eq13_intercept_sd_A2,
        "a1_form": fit.a1.form,
        "a1_reason": fit.a1.reason,
        "a1_sd": {
            "c1": fit.a1.c1_sd,
            "k1_per_A2": fit.a1.k1_sd_per_A2,
            "c2": fit.a1.c2_sd,
            "k2_per_A2": fit.a1.k2_sd_per_A2,
        },  # fmt: skip
        "a2_consistent": fit.a2_check.consistent,
        "points": {
            "x_A2": fit.x_A2,
            "rise_C": fit.rise_C,
            "rise_sd_C": fit.rise_sd_C,
            "a1": fit.a1_points,
            "a1_sd": fit.a1_points_sd,
        },  # fmt: skip
        "segments": jsonable(result.segments),
    }
