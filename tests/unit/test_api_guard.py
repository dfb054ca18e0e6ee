"""The API's safety parts in-process (no server): the same-origin guard, the token bucket,
upload decoding, and the routers through Starlette's TestClient with the sim driver."""

from __future__ import annotations

import asyncio
import concurrent.futures
from collections.abc import Awaitable, Callable
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI

from smalab.backend.api.app import create_app
from smalab.backend.api.guard import HostPolicy, SameOriginGuard, split_host
from smalab.backend.api.ratelimit import TokenBucket
from smalab.backend.api.uploads import UploadLimits, decode
from smalab.backend.errors import Invalid
from smalab.backend.settings import Settings

LIMITS = UploadLimits(body_bytes=10**7, csv_rows=10, spec_bytes=10**6)


Check = Callable[[httpx.AsyncClient], Awaitable[None]]


def in_process(app: FastAPI, check: Check, lifespan: bool = False) -> None:
    """Run `check` with an httpx client on `app` through its ASGI interface (and its lifespan)."""

    async def go() -> None:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1:8000") as c:
            if lifespan:
                async with app.router.lifespan_context(app):
                    await check(c)
            else:
                await check(c)

    # In a thread of its own: the browser tests' session-wide Playwright keeps an event
    # loop running in this one.
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        pool.submit(asyncio.run, go()).result()


def guarded(bound: str = "127.0.0.1", allowed: tuple[str, ...] = ()) -> FastAPI:
    app = FastAPI()

    @app.get("/api/x")
    def get_x() -> dict[str, bool]:
        return {"ok": True}

    @app.post("/api/x")
    def post_x() -> dict[str, bool]:
        return {"ok": True}

    @app.post("/api/estop")
    def estop() -> dict[str, bool]:
        return {"ok": True}

    app.add_middleware(SameOriginGuard, policy=HostPolicy(bound, allowed))
    return app


def test_split_host() -> None:
    assert split_host("LocalHost:8000") == ("localhost", "8000")
    assert split_host("[::1]:8000") == ("::1", "8000")
    assert split_host("example.org") == ("example.org", None)


def test_host_policy() -> None:
    p = HostPolicy("127.0.0.1", ["lab.example"])
    assert p.allows("127.0.0.1") and p.allows("127.0.0.2") and p.allows("::1") and p.allows("localhost")
    assert p.allows("lab.example") and not p.allows("evil.example") and not p.allows("10.0.0.5")
    assert HostPolicy("0.0.0.0").allows("10.0.0.5") and not HostPolicy("0.0.0.0").allows("evil.example")
    assert HostPolicy("127.0.0.1", ["*"]).allows("anything.example")


def test_guard_refuses_rebinding_cross_site_and_unproven_changes() -> None:
    in_process(guarded(), _guard_checks)


async def _guard_checks(c: httpx.AsyncClient) -> None:
    assert (await c.get("/api/x")).status_code == 200
    assert (await c.get("/api/x", headers={"Host": "evil.example"})).status_code == 403
    assert (await c.post("/api/x", json={})).status_code == 200  # JSON is the proof
    assert (await c.post("/api/x", content="a", headers={"Content-Type": "text/plain"})).status_code == 403
    assert (await c.post("/api/x", headers={"X-SMA-Lab": "1"})).status_code == 200
    assert (await c.post("/api/x", headers={"Authorization": "Bearer t"})).status_code == 200
    evil = {"Origin": "http://evil.example"}
    assert (await c.post("/api/x", json={}, headers=evil)).status_code == 403
    assert (await c.post("/api/x", json={}, headers={"Origin": "null"})).status_code == 403
    assert (await c.post("/api/x", json={}, headers={"Origin": "http://127.0.0.1:8000"})).status_code == 200
    r = await c.post(
        "/api/estop", content="a", headers={**evil, "Host": "evil.example", "Content-Type": "text/plain"}
    )
    assert r.status_code == 200  # open to everyone


def test_token_bucket_with_a_clock_passed_in() -> None:
    now = [0.0]
    b = TokenBucket(rate_per_s=2.0, burst=3, clock=lambda: now[0])
    assert [b.take("a") for _ in range(3)] == [0.0, 0.0, 0.0]
    assert b.take("a") == pytest.approx(0.5)
    assert b.take("b") == 0.0  # per client
    now[0] = 0.5
    assert b.take("a") == 0.0 and b.take("a") > 0


def test_decode_refuses_nesting_rows_and_size() -> None:
    with pytest.raises(Invalid, match="nested too deeply"):
        decode("application/json", b"[" * 100_000, LIMITS)
    rows = "t_s,T_C\n" + "".join(f"{i},30\n" for i in range(11)) + "\n" * 100
    body, ctype = _multipart("a.csv", rows.encode())
    with pytest.raises(Invalid, match="11 data rows; the limit is 10"):
        decode(ctype, body, LIMITS)
    body, ctype = _multipart("a.csv", b"t_s,T_C\n0,30\n10,35\n")
    assert decode(ctype, body, LIMITS)["kind"] == "table"
    with pytest.raises(Invalid, match="limit is 10"):
        decode(
            "application/json",
            b'{"kind": "steps", "name": "' + b"x" * 20 + b'"}',
            UploadLimits(10**6, 10, 10),
        )


def _multipart(name: str, data: bytes) -> tuple[bytes, str]:
    b = "XyZbOuNdArY"
    body = (
        (
            f'--{b}\r\nContent-Disposition: form-data; name="file"; filename="{name}"\r\n'
            f"Content-Type: text/csv\r\n\r\n"
        ).encode()
        + data
        + f"\r\n--{b}--\r\n".encode()
    )
    return body, f"multipart/form-data; boundary={b}"


@pytest.mark.filterwarnings("ignore:`control_layout` is deprecated:DeprecationWarning")  # view3d's viser call
def test_routers_in_process(tmp_path: Path) -> None:
    """The whole app with the sim driver, in this process (its loop in a child process)."""
    settings = Settings(storage_dir=tmp_path, sim_speed=20.0, viser_port=0)

    async def check(c: httpx.AsyncClient) -> None:
        assert (await c.get("/api/health")).json()["driver"] == "sim"
        made = await c.post("/api/trajectories", json={"kind": "steps", "steps": [{"T_C": 35, "hold_s": 10}]})
        assert made.status_code == 201
        listed = (await c.get("/api/trajectories")).json()
        assert listed["count"] == 1 and "spec" not in listed["data"][0]
        assert (await c.get(f"/api/trajectories/{made.json()['id']}")).json()["spec"]["kind"] == "steps"
        assert (await c.get("/api/runs/99")).status_code == 404  # NotFound -> 404, in errors.py
        assert (await c.post("/api/runs", json={"trajectory_id": 99})).status_code in (404, 422)
        r = await c.post("/api/reset", content="x", headers={"Content-Type": "text/plain"})
        assert r.status_code == 403
        assert (await c.get("/api/session")).json() == {"token_required": False, "signed_in": True}

    in_process(create_app(settings), check, lifespan=True)
