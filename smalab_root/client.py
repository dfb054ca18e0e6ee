"""A small client for a running instrument: `smalab.client.Lab`.

    from smalab.client import Lab

    with Lab("http://127.0.0.1:8000") as lab:
        traj = lab.upload_trajectory({"kind": "steps", "steps": [{"T_C": 40, "hold_s": 60}]})
        run = lab.start_run(traj["id"], metadata={"sample": "W3", "tags": ["step"]})
        done = lab.wait(run["id"], progress=True)
        ds = lab.load(run["id"])  # an xarray Dataset

HTTP through httpx, the telemetry WebSocket through websockets' synchronous client. A
refused request raises `LabError` with the server's status and words.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Literal
from urllib.parse import urlsplit, urlunsplit

import httpx

FINAL_STATES = ("complete", "stopped", "tripped", "incomplete")
Download = Literal["h5", "csv", "nc"]


class LabError(Exception):
    """The server refused a request: `status` (HTTP) and `detail` (its words)."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(f"{status}: {detail}")
        self.status = status
        self.detail = detail


class Lab:
    """One instrument's API. `token`: the bearer token a server bound beyond loopback asks
    for changes. Changes carry the X-SMA-Lab header the server's same-origin guard wants,
    and the operator lease's header once `take_control` has it."""

    def __init__(self, url: str = "http://127.0.0.1:8000", token: str | None = None, timeout_s: float = 30.0):
        self.url = url.rstrip("/")
        self.token = token
        headers = {"X-SMA-Lab": "smalab.client"}
        if token:
            headers["Authorization"] = f"Bearer {token}"
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout_s)

    def __enter__(self) -> Lab:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    # -- requests ------------------------------------------------------------------------
    def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        reply = self._http.request(method, path, **kwargs)
        if reply.is_error:
            try:
                detail = reply.json().get("detail", reply.text)
            except (json.JSONDecodeError, AttributeError):
                detail = reply.text
            raise LabError(reply.status_code, detail if isinstance(detail, str) else json.dumps(detail))
        return reply

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        return self._call(method, path, **kwargs).json()

    def health(self) -> dict[str, Any]:
        out: dict[str, Any] = self._json("GET", "/api/health")
        return out

    def take_control(self, holder: str = "script") -> dict[str, Any]:
        """Take the operator lease (others then watch read-only); renewed by every change."""
        lease: dict[str, Any] = self._json("POST", "/api/lease", json={"holder": holder})
        self._http.headers["X-Lease"] = lease["token"]
        return lease

    def release_control(self) -> None:
        """Give the operator lease back."""
        self._call("DELETE", "/api/lease")
        self._http.headers.pop("X-Lease", None)

    # -- trajectories and runs -------------------------------------------------------------
    def upload_trajectory(self, trajectory: dict[str, Any] | Path) -> dict[str, Any]:
        """A trajectory as a JSON object, or a JSON/CSV file; returns the stored one (with id)."""
        if isinstance(trajectory, Path):
            files = {"file": (trajectory.name, trajectory.read_bytes())}
            out: dict[str, Any] = self._json("POST", "/api/trajectories", files=files)
        else:
            out = self._json("POST", "/api/trajectories", json=trajectory)
        return out

    def start_run(
        self,
        trajectory_id: int | None = None,
        *,
        wires: list[dict[str, Any]] | None = None,
        controller: str = "paper",
        seed: int | None = None,
        preheat: bool = False,
        gains: dict[str, Any] | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Start a run (or queue it): one trajectory on every wire, or one program per wire."""
        body: dict[str, Any] = {"controller": controller, "preheat": preheat}
        if wires is not None:
            body = {"wires": wires, "preheat": preheat}
        else:
            body["trajectory_id"] = trajectory_id
        for key, value in (("seed", seed), ("gains", gains), ("metadata", metadata)):
            if value is not None:
                body[key] = value
        out: dict[str, Any] = self._json("POST", "/api/runs", json=body)
        return out

    def run(self, rid: int) -> dict[str, Any]:
        out: dict[str, Any] = self._json("GET", f"/api/runs/{rid}")
        return out

    def runs(self, q: str | None = None, tags: list[str] | None = None) -> list[dict[str, Any]]:
        """Every run, or those whose metadata holds `q` and every tag in `tags`."""
        params: list[tuple[str, str]] = [("q", q)] if q else []
        params += [("tag", t) for t in tags or []]
        out: list[dict[str, Any]] = self._json("GET", "/api/runs", params=params)["data"]
        return out

    def set_metadata(self, rid: int, patch: dict[str, Any]) -> dict[str, Any]:
        """Edit a run's metadata (a JSON merge patch: a key set to None is removed)."""
        out: dict[str, Any] = self._json("PATCH", f"/api/runs/{rid}", json=patch)
        return out

    def stop(self, rid: int) -> dict[str, Any]:
        out: dict[str, Any] = self._json("POST", f"/api/runs/{rid}/stop")
        return out

    def wait(
        self,
        rid: int,
        timeout_s: float | None = None,
        progress: bool | Callable[[dict[str, Any]], None] = False,
        poll_s: float = 0.5,
    ) -> dict[str, Any]:
        """Block until run `rid` ends; returns its record. `progress`: True prints a line as
        it goes, or a function called with the record at each poll. Raises TimeoutError."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        report = _print_progress if progress is True else progress or None
        while True:
            run = self.run(rid)
            if report is not None:
                report(run)
            if run["state"] in FINAL_STATES:
                if progress is True:
                    print(file=sys.stderr)  # noqa: T201
                return run
            if end is not None and time.monotonic() > end:
                raise TimeoutError(f"run {rid} is still {run['state']} after {timeout_s} s")
            time.sleep(poll_s)

    # -- data ---------------------------------------------------------------------------------
    def download(self, rid: int, out: Path, what: Download = "h5") -> Path:
        """The run's file (h5), its CSV or its netCDF export, to `out`."""
        with self._http.stream("GET", f"/api/runs/{rid}/data.{what}") as reply:
            if reply.is_error:
                reply.read()
                raise LabError(reply.status_code, reply.text)
            with out.open("wb") as fh:
                for chunk in reply.iter_bytes():
                    fh.write(chunk)
        return out

    def load(self, rid: int) -> Any:
        """The run as an xarray Dataset (`smalab.load_run` of its file)."""
        import io

        from smalab.backend.export import dataset

        return dataset(io.BytesIO(self._call("GET", f"/api/runs/{rid}/data.h5").content))

    def telemetry(
        self, run_id: int | None = None, timeout_s: float | None = None
    ) -> Iterator[dict[str, Any]]:
        """The telemetry WebSocket's messages as dicts (`status`, `telemetry`, `run_event`,
        `safety_event`; docs/api.md), as they come, starting with `status`.

        With `run_id`: only that run's — each `telemetry` batch cut to the ticks of that run
        (batches without one are left out), its `run_event`s, and the `safety_event`s from
        its start on — ending after its `run_ended`; a run still queued or planning is
        waited for; for one already over it ends after `status` and what was on its way
        (at most 2 s). A `LabError` (404) if there is no such run. The socket is opened
        before the run's state is read, so a run that ends in between is not missed; the
        state is read again every 2 s as well. Its record may say `running` a moment after
        its `run_ended` (its figures being made): `wait` for the record. `timeout_s`: the
        longest wait for the next message it yields (TimeoutError)."""
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        parts = urlsplit(self.url)
        ws_url = urlunsplit(
            ("wss" if parts.scheme == "https" else "ws", parts.netloc, "/ws/telemetry", "", "")
        )
        protocols = [Subprotocol(p) for p in ("smalab", *([f"bearer.{self.token}"] if self.token else []))]
        with connect(ws_url, subprotocols=protocols, max_size=2**24, open_timeout=timeout_s) as ws:
            if run_id is None:
                while True:
                    yield json.loads(ws.recv(timeout=timeout_s))
            watch = _RunWatch(run_id)
            yield json.loads(ws.recv(timeout=timeout_s))  # `status`, sent on connecting
            state = self.run(run_id)["state"]  # read after subscribing: an end from here on is seen
            watch.started = state not in ("queued", "planning")
            now = time.monotonic()
            checked = now
            over = now + _DRAIN_S if state in FINAL_STATES else None  # then only what is on its way
            deadline = None if timeout_s is None else now + timeout_s
            while over is None or now < over:
                wait = min(t - now for t in (checked + _RECHECK_S, over, deadline) if t is not None)
                try:
                    raw = ws.recv(timeout=max(wait, 0.0))
                except TimeoutError:
                    raw = None
                now = time.monotonic()
                message = watch.take(json.loads(raw)) if raw is not None else None
                if message is not None:
                    yield message
                    if watch.ended:
                        return
                    now = time.monotonic()
                    deadline = None if timeout_s is None else now + timeout_s
                if over is None and now - checked >= _RECHECK_S:  # an end its messages did not show
                    checked = now
                    if self.run(run_id)["state"] in FINAL_STATES:
                        over = now + _DRAIN_S
                if over is None and deadline is not None and now >= deadline:
                    raise TimeoutError(f"no message of run {run_id} in {timeout_s} s")


_RECHECK_S = 2.0  # s: how often `Lab.telemetry(run_id=...)` reads the run's state again
# s: how long it reads on once the run's state says it is over (a run that ended between the
# socket's opening and that read has its last batches and its run_ended on the way)
_DRAIN_S = 2.0


class _RunWatch:
    """What `Lab.telemetry(run_id=...)` passes on of the socket's messages: one run's."""

    def __init__(self, run_id: int) -> None:
        self.run_id = run_id
        self.started = False  # its first tick or run_started seen (or it was running)
        self.ended = False

    def take(self, message: dict[str, Any]) -> dict[str, Any] | None:
        kind = message.get("type")
        if kind == "telemetry":
            mine = [i for i, r in enumerate(message.get("run_id", [])) if r == self.run_id]
            if not mine:
                return None
            self.started = True
            return _ticks(message, mine)
        if kind == "run_event":
            if message.get("run_id") != self.run_id:
                return None
            self.started = self.started or message.get("kind") == "run_started"
            self.ended = message.get("kind") == "run_ended"
            return message
        if kind == "safety_event":
            return message if self.started else None
        return None


def _ticks(batch: dict[str, Any], keep: list[int]) -> dict[str, Any]:
    """A telemetry batch cut to the ticks at `keep`: per-tick lists (`tick`, `t_s`, ...) and
    per-wire or per-joint lists of them (`T_meas_C[w][]`, ...); the rest as it is."""
    n = len(batch["tick"])
    if len(keep) == n:
        return batch
    out: dict[str, Any] = {}
    for key, value in batch.items():
        if isinstance(value, list) and value and all(isinstance(v, list) and len(v) == n for v in value):
            out[key] = [[row[i] for i in keep] for row in value]
        elif isinstance(value, list) and len(value) == n:
            out[key] = [value[i] for i in keep]
        else:
            out[key] = value
    return out


def _print_progress(run: dict[str, Any]) -> None:
    print(f"\rrun {run['id']}: {run['state']} {100 * run['progress']:5.1f} %", end="", file=sys.stderr)  # noqa: T201
