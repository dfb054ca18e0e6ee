"""The recorder: the active run's file, and finishing runs off the pump's path.

Rows arrive from the pump in batches, possibly before the run's `run_started`
event (they are held until it comes). Each batch and each event goes into the
file's tail journal at once (one os.write: a SIGKILLed server loses none of
them, `runfile.repair` replays it); the file itself is flushed every FLUSH_S,
with the free space checked first (an SWMR flush per batch would cost 11-15 %
of a core: docs/data.md). A storage fault (a write error,
or free space under the margin) never escapes: the recorder asks for a trip
(outputs off) and the run ends tripped with the reason. Finishing a run
closes its file at once; its figures and derived columns (strains, stress),
which read the whole file, are computed on the finisher thread, which then
updates the index and calls back.

Each file carries the run's uuid, ISO start time, the software's versions and
its metadata from the start. A metadata edit goes to the index at once and to
the file's attributes: at its close if it is being recorded, else on the
finisher thread (one writer at a time, after the run's own figures).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smalab.backend.errors import NotFound
from smalab.backend.storage import metadata, runfile
from smalab.backend.storage.errors import CorruptRunFile, StorageError
from smalab.backend.storage.index import Index
from smalab.backend.storage.index_rows import LIVE_STATES, RunRow
from smalab.backend.storage.provenance import iso_time, versions
from smalab.backend.storage.space import shortage

log = logging.getLogger("smalab")
MIRROR_RETRY_S = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)  # s between tries of a locked metadata write

FLUSH_S = 0.5  # the run file is flushed at least this often (the rows between are in its journal)

Metrics = Callable[[Path, float | None], list[dict[str, Any]] | None]
Finished = Callable[[int, str, str | None], None]  # (run id, state, reason), on the finisher thread
Derived = Callable[[Path], dict[str, NDArray[Any]]]  # a finished file's derived columns (runfile.DERIVED)


@dataclass
class Recording:
    run_id: int
    writer: runfile.RunWriter | None  # None: the file could not be made
    tick0: int
    start_s: float | None
    duration_s: float
    path: Path
    end: tuple[int, str, str | None] | None = None  # (tick, state, reason) from run_ended
    fault: str | None = None  # a storage fault: the run ends tripped with this
    last_flush: float = field(default_factory=time.monotonic)


class Recorder:
    def __init__(
        self,
        index: Index,
        storage: Path,
        n_wires: int,
        tick_s: float,
        min_free_mb: float,
        metrics: Metrics,
        trip: Callable[[str], None],
        finished: Finished,
        derived: Derived | None = None,
        n_joints: int = 0,
    ) -> None:
        self.index = index
        self.n_joints = n_joints
        self.storage = storage
        self.n_wires = n_wires
        self.tick_s = tick_s
        self.min_free_mb = min_free_mb
        self._metrics = metrics
        self._trip = trip
        self._finished = finished
        self._derived = derived
        self._closing = threading.RLock()  # a run's close and a metadata edit of it, one at a time
        self.rec: Recording | None = None
        self._held: dict[int, list[NDArray[np.void]]] = {}
        self._done: set[int] = set()  # finished runs: late rows of theirs are dropped
        self._finisher = ThreadPoolExecutor(1, thread_name_prefix="smalab-finisher")
        self._futures: list[Future[None]] = []
        self.last_tick = -1
        versions()  # found once (git is asked for the commit), not on the pump's path at a run's start

    # -- space ---------------------------------------------------------------
    def space_problem(self) -> str | None:
        """Why a run may not record now (free space under the margin), or None."""
        try:
            return shortage(self.storage, self.min_free_mb)
        except OSError as exc:
            return f"storage {self.storage} cannot be checked: {exc}"

    # -- a run's life ---------------------------------------------------------
    def start(self, run_id: int, path: Path, attrs: dict[str, Any], tick0: int, duration_s: float) -> None:
        with self._closing:  # a metadata edit sees the file either not made or being recorded
            self._start(run_id, path, attrs, tick0, duration_s)

    def _start(self, run_id: int, path: Path, attrs: dict[str, Any], tick0: int, duration_s: float) -> None:
        writer: runfile.RunWriter | None = None
        attrs = {**attrs, **self._identity(run_id)}
        fault = self.space_problem()
        if fault is None:
            try:
                writer = runfile.RunWriter(
                    path, self.n_wires, attrs, tick0, self.tick_s, min_free_mb=self.min_free_mb,
                    n_joints=self.n_joints,
                )  # fmt: skip
            except (StorageError, OSError) as exc:
                fault = f"the run file could not be created: {exc}"
        start_s = None if attrs.get("preheat") else 0.0
        self.rec = Recording(run_id, writer, tick0, start_s, duration_s, path)
        for chunk in self._held.pop(run_id, []):
            self._write(chunk)
        if fault is not None:
            self._fault(fault)

    def _identity(self, run_id: int) -> dict[str, Any]:
        """What a run file carries to be cited: uuid, start time, versions, metadata."""
        run = self.index.run(run_id)
        found = versions()
        self.index.update_run(run_id, versions=found)
        if run is None:
            return {"versions": found}
        return {
            "uuid": run.uuid,
            "start_time": iso_time(run.started_s if run.started_s is not None else time.time()),
            "versions": found,
            "metadata": run.metadata,
        }

    def set_metadata(self, rid: int, patch: dict[str, Any]) -> RunRow:
        """Merge a metadata patch (RFC 7396) into run `rid`'s: checked (Invalid, nothing changed),
        stored in the index, mirrored into its file's attributes (see the module doc)."""
        run = self.index.run(rid)
        if run is None:
            raise NotFound(f"no run {rid}")
        meta = metadata.checked(metadata.merge_patch(run.metadata, patch))
        self.index.update_run(rid, metadata=meta)
        with self._closing:
            recording = self.rec is not None and self.rec.run_id == rid  # its close writes it
            path = Path(run.path)
            if not recording and path.exists():
                self._futures.append(self._finisher.submit(self._mirror, rid, path))
        out = self.index.run(rid)
        assert out is not None
        return out

    def _mirror(self, rid: int, path: Path) -> None:
        run = self.index.run(rid)
        if run is None:
            return
        # A reader elsewhere (h5py in a notebook, a test polling) holding the file open makes
        # HDF5's file lock refuse the write for a moment: try again for about 6 s before
        # leaving the metadata in the index only.
        for wait_s in (*MIRROR_RETRY_S, None):
            try:
                runfile.set_attrs(path, {"metadata": run.metadata}, "writing its metadata")
                return
            except StorageError as exc:
                if wait_s is None or "unable to lock file" not in str(exc):
                    log.error("run %s: metadata kept in the index only: %s", rid, exc)
                    return
                time.sleep(wait_s)

    def append(self, rows: NDArray[np.void]) -> None:
        """Rows from the ring: each to its run's file (or held until its run starts)."""
        if not len(rows):
            return
        self.last_tick = int(rows["tick"][-1])
        ids = rows["run_id"]
        for rid in np.unique(ids[ids != 0]):
            rid_i = int(rid)
            chunk = rows[ids == rid]
            if self.rec is not None and self.rec.run_id == rid_i:
                self._write(chunk)
            elif rid_i not in self._done:
                self._held.setdefault(rid_i, []).append(chunk)

    def event(self, run_id: int | None, record: dict[str, Any], always: bool = False) -> None:
        """An event into the active run's file (its own, or `always`: trips and resets)."""
        rec = self.rec
        if rec is None or rec.writer is None or rec.fault is not None:
            return
        if always or run_id == rec.run_id:
            try:
                rec.writer.event(record)
            except (StorageError, OSError) as exc:
                self._fault(f"recording failed: {exc}")

    def run_events(self, run: RunRow) -> list[dict[str, Any]]:
        """A run's events. While it is recorded, whole: those in its file and those its writer
        holds until the next flush (`RunWriter.events`); else its file's (none before it has one).
        Raises CorruptRunFile for a finished run's unreadable file."""
        rec = self.rec
        if rec is not None and rec.run_id == run.id and rec.writer is not None:
            return rec.writer.events()
        path = Path(run.path)
        if not path.exists():
            if run.started_s is not None and run.state not in LIVE_STATES:
                raise NotFound(f"run {run.id}'s file {path.name} is missing: its events are not there")
            return []  # queued, or refused before its file
        try:
            return runfile.read_events(path)
        except CorruptRunFile:
            if run.state not in LIVE_STATES:
                raise
            return []  # the file made a moment ago, its events dataset not yet

    def preheat_done(self, run_id: int, start_s: float | None) -> None:
        if self.rec is not None and self.rec.run_id == run_id:
            self.rec.start_s = start_s

    def ended(self, run_id: int, tick: int, state: str, reason: str | None) -> None:
        if self.rec is not None and self.rec.run_id == run_id:
            self.rec.end = (tick, state, reason)

    def refused(self, run_id: int) -> None:
        self._held.pop(run_id, None)
        self._done.add(run_id)

    def tend(self) -> bool:
        """After each batch: flush when due (space checked first), finish a run whose rows are
        all in. True when a run finished (the rig is free)."""
        rec = self.rec
        if rec is None:
            return False
        if time.monotonic() - rec.last_flush >= FLUSH_S:
            rec.last_flush = time.monotonic()
            problem = self.space_problem()
            if problem is not None:
                self._fault(problem)
            else:
                self._flush(rec)
            self.index.update_run(rec.run_id, progress=self.progress(rec))
        if rec.end is not None and self.last_tick >= rec.end[0]:
            _, state, reason = rec.end
            if rec.fault is not None:
                state, reason = "tripped", rec.fault
            self.finish(state, reason)
            return True
        return False

    def progress(self, rec: Recording) -> float:
        if rec.start_s is None or rec.duration_s <= 0:
            return 0.0
        elapsed = (self.last_tick - rec.tick0) * self.tick_s - rec.start_s
        return float(min(max(elapsed / rec.duration_s, 0.0), 1.0))

    def finish(self, state: str, reason: str | None) -> None:
        """Close the active run's file now; its figures and index row on the finisher thread."""
        with self._closing:
            rec = self.rec
            if rec is None:
                return
            self.rec = None
            self._done.add(rec.run_id)
            progress = 1.0 if state == "complete" else self.progress(rec)
            final: dict[str, Any] = {"state": state, "reason": reason or ""}
            if rec.start_s is not None:
                final["start_s"] = rec.start_s
            run = self.index.run(rec.run_id)
            if run is not None:
                final["metadata"] = run.metadata  # with any edit made during the run
            if rec.writer is not None:
                try:
                    rec.writer.close(final)
                except (StorageError, OSError) as exc:
                    log.error("run %s: its file could not be closed: %s", rec.run_id, exc)
                    if state == "complete":
                        state, reason = "tripped", f"the run file could not be closed: {exc}"
            self._futures = [f for f in self._futures if not f.done()]
            self._futures.append(self._finisher.submit(self._figures, rec, state, reason, progress))

    def _figures(self, rec: Recording, state: str, reason: str | None, progress: float) -> None:
        metrics = None
        if rec.writer is not None:
            try:
                metrics = self._metrics(rec.path, rec.start_s)
                if metrics is not None:
                    runfile.set_attrs(rec.path, {"metrics": metrics})
            except Exception:
                log.exception("run %s: figures could not be computed", rec.run_id)
            if self._derived is not None and rec.writer.fault is None:
                try:
                    runfile.write_derived(rec.path, self._derived(rec.path))
                except Exception:
                    log.exception("run %s: its derived columns could not be written", rec.run_id)
        self.index.update_run(
            rec.run_id, state=state, reason=reason, ended_s=time.time(), metrics=metrics, progress=progress
        )
        try:
            self._finished(rec.run_id, state, reason)
        except Exception:
            log.exception("run %s: what follows its end failed", rec.run_id)

    def wait_finished(self, timeout_s: float = 30.0) -> None:
        """Every finished run's figures and index row written (for close and tests)."""
        for f in list(self._futures):
            with contextlib.suppress(Exception):
                f.result(timeout_s)

    def close(self) -> None:
        self.wait_finished()
        self._finisher.shutdown(wait=True)

    # -- writing -----------------------------------------------------------------
    def _write(self, chunk: NDArray[np.void]) -> None:
        rec = self.rec
        if rec is None or rec.writer is None or rec.fault is not None:
            return
        try:
            rec.writer.append(chunk)
        except (StorageError, OSError) as exc:
            self._fault(f"recording failed: {exc}")

    def _flush(self, rec: Recording) -> None:
        if rec.writer is None or rec.fault is not None:
            return
        try:
            rec.writer.flush()
        except (StorageError, OSError) as exc:
            self._fault(f"recording failed: {exc}")

    def _fault(self, reason: str) -> None:
        """Outputs off, and the run ends tripped with this reason when the loop says it ended."""
        rec = self.rec
        if rec is None or rec.fault is not None:
            return
        rec.fault = reason
        log.error("run %s: %s; tripping", rec.run_id, reason)
        try:
            self._trip(reason)
        except Exception:  # the loop is gone: end the run here
            log.exception("run %s: the trip could not be sent", rec.run_id)
            self.finish("tripped", reason)
