"""A real `smalab serve` in a subprocess on a free port, for API tests."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
from websockets.sync.client import ClientConnection, connect


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    def __init__(
        self,
        storage: Path,
        speed: float | None = 20.0,
        host: str = "127.0.0.1",
        port: int | None = None,
        args: tuple[str, ...] = (),
        **env: str,
    ) -> None:
        self.args = args
        self.storage = storage
        self.port = port or free_port()
        self.host = host
        self.url = f"http://127.0.0.1:{self.port}"
        self.ws_url = f"ws://127.0.0.1:{self.port}/ws/telemetry"
        self.speed = speed
        self.env = {"SMALAB_ALLOW_TEST_COMMANDS": "true", "SMALAB_VISER_PORT": str(free_port()), **env}
        self.proc: subprocess.Popen[str] | None = None
        self.http = httpx.Client(base_url=self.url, timeout=30.0)

    def start(self, wait: bool = True) -> Server:
        cmd = [
            sys.executable,
            "-m",
            "smalab.backend.cli",
            "serve",
            "--host",
            self.host,
            "--port",
            str(self.port),
        ]
        cmd += ["--storage", str(self.storage), *self.args]
        if self.speed is not None:
            cmd += ["--sim-speed", str(self.speed)]
        self.storage.mkdir(parents=True, exist_ok=True)
        self.log = self.storage / f"server-{self.port}.log"
        with self.log.open("a") as log:  # a file, not a pipe: a full pipe would block the server
            self.proc = subprocess.Popen(
                cmd, env={**os.environ, **self.env}, stdout=log, stderr=subprocess.STDOUT, text=True
            )
        if wait:
            self.wait_healthy()
        return self

    def wait_healthy(self, timeout_s: float = 60.0) -> dict[str, Any]:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            assert self.proc is not None
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited {self.proc.returncode}:\n{self.log.read_text()}")
            with contextlib.suppress(httpx.HTTPError):
                r = self.http.get("/api/health")
                if r.status_code == 200 and r.json()["status"] == "ok":
                    return dict(r.json())
            time.sleep(0.1)
        raise TimeoutError("server did not become healthy")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.http.close()

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.kill()
        self.proc.wait(10)

    def __enter__(self) -> Server:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- helpers -------------------------------------------------------------
    def upload(self, spec: dict[str, Any]) -> dict[str, Any]:
        r = self.http.post("/api/trajectories", json=spec)
        assert r.status_code == 201, r.text
        return dict(r.json())

    def start_run(self, traj_id: int, **body: Any) -> dict[str, Any]:
        r = self.http.post("/api/runs", json={"trajectory_id": traj_id, **body})
        assert r.status_code == 201, r.text
        return dict(r.json())

    def wait_run(self, run_id: int, timeout_s: float = 60.0) -> dict[str, Any]:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            run = self.http.get(f"/api/runs/{run_id}").json()
            if run["state"] not in ("queued", "running"):
                return dict(run)
            time.sleep(0.1)
        raise TimeoutError(f"run {run_id} did not finish")

    def wait_for(self, predicate: Any, timeout_s: float = 20.0) -> dict[str, Any]:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            h = self.http.get("/api/health").json()
            if predicate(h):
                return dict(h)
            time.sleep(0.05)
        raise TimeoutError("condition not met")


@contextlib.contextmanager
def telemetry(server: Server) -> Iterator[ClientConnection]:
    with connect(server.ws_url, max_size=2**26, open_timeout=10) as ws:
        hello = json.loads(ws.recv(timeout=10))
        assert hello["type"] == "status"
        yield ws


def messages(ws: ClientConnection, seconds: float) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            out.append(json.loads(ws.recv(timeout=max(end - time.monotonic(), 0.01))))
        except TimeoutError:
            break
    return out
