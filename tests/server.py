"""A real `smalab serve` in a subprocess on a free port, for API tests."""

from __future__ import annotations

import base64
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


def wait_file_metadata(path: Path, ok: Any, timeout_s: float = 30.0) -> dict[str, Any]:
    """The run file's metadata attribute once ok(metadata) holds. While the server has the
    file open to write it (HDF5's file lock) a read is refused: that is tried again."""
    from smalab.backend.storage import runfile
    from smalab.backend.storage.errors import CorruptRunFile

    end = time.monotonic() + timeout_s
    meta: Any = None
    while time.monotonic() < end:
        try:
            meta = json.loads(runfile.read_attrs(path).get("metadata", "{}"))
        except CorruptRunFile as exc:
            if "unable to lock file" not in str(exc):
                raise
        else:
            if ok(meta):
                return dict(meta)
        time.sleep(0.1)
    raise AssertionError(f"{path}: metadata {meta}")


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
        log_dir: Path | None = None,  # default: the storage folder (not on a full disk)
        **env: str,
    ) -> None:
        self.args = args
        self.log_dir = log_dir
        self.storage = storage
        self.port = port or free_port()
        self.host = host
        reach = "127.0.0.1" if host in ("0.0.0.0", "::") else host  # bound to all: reach it on loopback
        self.url = f"http://{reach}:{self.port}"
        self.ws_url = f"ws://{reach}:{self.port}/ws/telemetry"
        self.speed = speed
        self.env = {"SMALAB_ALLOW_TEST_COMMANDS": "true", "SMALAB_VISER_PORT": str(free_port()), **env}
        self.proc: subprocess.Popen[str] | None = None
        # X-SMA-Lab: the same-origin proof a change needs (docs/security.md), as the panel sends it
        self.http = httpx.Client(base_url=self.url, timeout=30.0, headers={"X-SMA-Lab": "tests"})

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
        self.log = (self.log_dir or self.storage) / f"server-{self.port}.log"
        with self.log.open("a") as log:  # a file, not a pipe: a full pipe would block the server
            self.proc = subprocess.Popen(
                cmd, env={**os.environ, **self.env}, stdout=log, stderr=subprocess.STDOUT, text=True
            )
        if wait:
            try:
                self.wait_healthy()
            except BaseException:  # `with Server(...)` never exits a server that did not start
                self.stop()
                raise
        return self

    def wait_healthy(self, timeout_s: float = 180.0) -> dict[str, Any]:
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
        try:
            return self.start()
        except BaseException:  # a server that did not become healthy is stopped, not leaked
            self.stop()
            raise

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
            if run["state"] not in ("queued", "planning", "running"):
                return dict(run)
            time.sleep(0.1)
        raise TimeoutError(f"run {run_id} did not finish")

    def wait_for(self, predicate: Any, timeout_s: float = 20.0) -> dict[str, Any]:
        end = time.monotonic() + timeout_s
        h: dict[str, Any] = {}
        while time.monotonic() < end:
            h = self.http.get("/api/health").json()
            if predicate(h):
                return dict(h)
            time.sleep(0.05)
        raise TimeoutError(f"condition not met in {timeout_s} s; the last health: {h}")

    def view_when(self, predicate: Any, timeout_s: float = 60.0) -> dict[str, Any]:
        """GET /api/view until `predicate` holds for it (the view redraws about 30 times a second)."""
        end = time.monotonic() + timeout_s
        v: dict[str, Any] = {}
        while time.monotonic() < end:
            v = self.http.get("/api/view").json()
            if predicate(v):
                return dict(v)
            time.sleep(0.05)
        raise TimeoutError(f"the 3D view did not get there in {timeout_s} s; it shows: {v}")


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


class SilentSocket:
    """A telemetry WebSocket that completes the handshake and then never reads:
    a stuck or hostile watcher. Its receive buffer is kept small so the server's
    sends back up within seconds. `read_close()` reads on (everything buffered)
    until the server's close frame or the end of the stream."""

    def __init__(self, server: Server, rcvbuf: int = 16384) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(10.0)
        self.sock.connect(("127.0.0.1", server.port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                "GET /ws/telemetry HTTP/1.1\r\n"
                f"Host: 127.0.0.1:{server.port}\r\n"
                f"Origin: {server.url}\r\n"
                "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError("the server closed the socket during the handshake")
            head += chunk
        if not head.startswith(b"HTTP/1.1 101"):
            raise ConnectionError(head.decode(errors="replace"))

    def read_close(self, timeout_s: float = 30.0) -> tuple[int, str] | None:
        """(code, reason) of the server's close frame; None if the stream ended without one."""
        buf = bytearray()
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            frame = _frame(buf)
            if frame is not None:
                opcode, payload, used = frame
                del buf[:used]
                if opcode == 8:
                    code = int.from_bytes(payload[:2], "big") if len(payload) >= 2 else 1005
                    return code, payload[2:].decode(errors="replace")
                continue
            try:
                chunk = self.sock.recv(1 << 20)
            except TimeoutError:
                continue
            if not chunk:
                return None
            buf += chunk
        raise TimeoutError("no close from the server")

    def close(self) -> None:
        self.sock.close()


def _frame(buf: bytearray) -> tuple[int, bytes, int] | None:
    """One unmasked server frame from the front of buf: (opcode, payload, bytes used)."""
    if len(buf) < 2:
        return None
    n, at = buf[1] & 0x7F, 2
    if n == 126:
        if len(buf) < 4:
            return None
        n, at = int.from_bytes(buf[2:4], "big"), 4
    elif n == 127:
        if len(buf) < 10:
            return None
        n, at = int.from_bytes(buf[2:10], "big"), 10
    if len(buf) < at + n:
        return None
    return buf[0] & 0x0F, bytes(buf[at : at + n]), at + n
