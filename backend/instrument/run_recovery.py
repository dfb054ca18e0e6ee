"""At start-up, what a killed server left unfinished: its runs marked incomplete (or the final
state their file had got) and their files repaired from the tail journal."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from smalab.backend.storage import runfile
from smalab.backend.storage.index import Index
from smalab.backend.storage.index_rows import FINAL_STATES, RunRow

log = logging.getLogger("smalab")
# The `server_lost` event a repaired run's file gets (smalab.backend.loop.process.loop_main is
# what turns the outputs off: SIGTERM from the kernel when its parent dies, PR_SET_PDEATHSIG,
# and a check of its parent every wake; then every output off as it returns).
SERVER_LOST = (
    "the server ended without closing the run (killed or crashed); this is its last recorded row. "
    "The loop process turns every output off when the server is gone (it is sent SIGTERM when "
    "its parent dies and checks its parent every wake); a board with a watchdog also switches "
    "off once the loop stops sending"
)


def recover(index: Index, metrics: Callable[[Path], list[dict[str, Any]] | None]) -> list[RunRow]:
    """Runs a killed server left unfinished: incomplete, files repaired (a run killed while
    its file was being closed keeps the state its file had got: stopped, say). A journal
    whose file is missing is deleted. `metrics` gives a repaired file's figures. Returns them."""
    out = []
    for run in index.unfinished():
        path = Path(run.path)
        figures = None
        state, reason = "incomplete", "the server stopped first"
        if run.state == "running" and path.exists():
            reason = "the server stopped during the run"
            try:
                runfile.repair(
                    path,
                    {"state": "incomplete", "reason": reason,
                     "metadata": run.metadata},  # with any edit made during the run
                    SERVER_LOST,
                )  # fmt: skip
                attrs = runfile.read_attrs(path)
                if attrs.get("state") in FINAL_STATES:  # what the file had got, or "incomplete"
                    state, reason = str(attrs["state"]), str(attrs.get("reason") or "")
                figures = metrics(path)
            except Exception as exc:  # a file we cannot read is reported, not hidden
                log.error("run %s: file %s could not be repaired: %s", run.id, path, exc)
        elif run.state == "running":
            reason = "the server stopped before the run's file was made"
        journal = runfile.journal_path(path)
        if not path.exists() and journal.is_file():
            journal.unlink(missing_ok=True)
            log.warning("run %s: its journal %s deleted: its file is missing", run.id, journal)
        index.update_run(run.id, state=state, reason=reason, metrics=figures)
        out.append(run)
    return out
