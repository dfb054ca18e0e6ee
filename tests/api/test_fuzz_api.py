"""schemathesis against the real server's /openapi.json: no input makes a 5xx."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from tests.server import Server


def test_schemathesis_finds_no_server_error(tmp_path: Path) -> None:
    exe = shutil.which("schemathesis") or str(Path(sys.executable).with_name("schemathesis"))
    with Server(tmp_path, speed=20.0) as srv:
        srv.upload({"kind": "steps", "steps": [{"T_C": 30, "hold_s": 5}]})  # so that ids exist
        p = subprocess.run(
            [
                exe, "run", f"{srv.url}/openapi.json",
                "--checks", "not_a_server_error",
                "--max-examples", "40",
                "--generation-deterministic",
                "--request-timeout", "20",
                # the panel's same-origin proof, so that changes reach their handlers
                "--header", "X-SMA-Lab: fuzz",
            ],
            capture_output=True,
            text=True,
            timeout=600,
            cwd=tmp_path,  # schemathesis keeps a cache folder where it runs
        )  # fmt: skip
        assert srv.http.get("/api/health").json()["status"] == "ok"  # still standing
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    assert " passed" in p.stdout and "failed" not in p.stdout.split("SUMMARY")[-1]
