"""Safe by default (issue 13 §1, §2, §5) against a real `smalab serve`: no control from another
web page (DNS rebinding, cross-site simple requests), the token beyond loopback, inputs that
would hurt the server. Real HTTP (httpx) and WebSocket (websockets) clients."""

from __future__ import annotations

import json
from collections.abc import Iterator

import httpx
import pytest
from websockets.exceptions import InvalidHandshake, InvalidStatus
from websockets.sync.client import connect

from tests.server import Server

TOKEN = "s3cret-token-for-tests-0123"
STEPS = {"kind": "steps", "steps": [{"T_C": 35, "hold_s": 20}]}
EVIL = "http://evil.example:8765"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("sec"), speed=20.0, SMALAB_MAX_UPLOAD_ROWS="100") as srv:
        yield srv


@pytest.fixture(scope="module")
def token_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """Bound to 127.0.0.2 with a token: the token is enforced on any server that has one."""
    with Server(
        tmp_path_factory.mktemp("tok"),
        host="127.0.0.2",
        SMALAB_AUTH_TOKEN=TOKEN,
        SMALAB_PREVIEW_PER_S="0.5",
        SMALAB_PREVIEW_BURST="3",
    ) as srv:
        yield srv


def raw(server: Server) -> httpx.Client:
    """A client without the tests' same-origin header: what a web page's request looks like."""
    return httpx.Client(base_url=server.url, timeout=30.0)


def ws_refused(url: str, **kw: object) -> bool:
    try:
        with connect(url, open_timeout=30, **kw) as ws:
            ws.recv(timeout=30)
    except (InvalidStatus, InvalidHandshake, OSError):
        return True
    except Exception:  # closed by the server before or right after the handshake
        return True
    return False


def test_dns_rebinding_is_refused(server: Server) -> None:
    evil = {"Host": "evil.example:8765", "Origin": EVIL}
    before = server.http.get("/api/gains").json()
    with raw(server) as c:
        r = c.patch("/api/gains", json={"paper": {"kp": 999}}, headers=evil)
        assert r.status_code == 403 and "evil.example" in r.json()["detail"]
        assert c.post("/api/trajectories", json=STEPS, headers=evil).status_code == 403
        assert c.get("/api/health", headers={"Host": "evil.example:8765"}).status_code == 403
        # a served name still works
        assert c.get("/api/health", headers={"Host": f"localhost:{server.port}"}).status_code == 200
    assert server.http.get("/api/gains").json() == before
    assert ws_refused(server.ws_url, additional_headers={"Host": "evil.example:8765", "Origin": EVIL})


def test_cross_site_simple_requests_change_nothing(server: Server) -> None:
    traj = server.upload(STEPS)
    count = server.http.get("/api/trajectories").json()["count"]
    with raw(server) as c:
        for headers in ({"Origin": EVIL, "Content-Type": "text/plain"}, {"Content-Type": "text/plain"}):
            r = c.post("/api/reset", content="x", headers=headers)
            assert r.status_code == 403, r.text
            assert (
                c.post(
                    "/api/runs", content=json.dumps({"trajectory_id": traj["id"]}), headers=headers
                ).status_code
                == 403
            )
        files = {"file": ("t.csv", b"t_s,T_C\n0,30\n10,35\n", "text/csv")}
        assert c.post("/api/trajectories", files=files, headers={"Origin": EVIL}).status_code == 403
        assert c.post("/api/trajectories", files=files).status_code == 403  # no proof at all
        # JSON from another origin: the Origin check refuses it too
        assert c.post("/api/trajectories", json=STEPS, headers={"Origin": EVIL}).status_code == 403
        # the panel's own origin, with JSON: fine
        own = {"Origin": server.url}
        assert c.post("/api/trajectories", json=STEPS, headers=own).status_code == 201
        # the emergency stop stays open to everyone
        r = c.post("/api/estop", headers={"Origin": EVIL, "Content-Type": "text/plain"})
        assert r.status_code == 200, r.text
    server.wait_for(lambda h: h["safety"]["tripped"])  # the stop went through
    assert server.http.get("/api/runs").json()["count"] == 0
    assert server.http.get("/api/trajectories").json()["count"] == count + 1
    server.http.post("/api/reset")
    server.wait_for(lambda h: not h["safety"]["tripped"])


def test_websocket_from_another_origin_is_refused(server: Server) -> None:
    assert ws_refused(server.ws_url, origin=EVIL)
    with connect(server.ws_url, origin=server.url, open_timeout=30) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "status"


def test_deeply_nested_json_is_a_422(server: Server) -> None:
    deep = "[" * 100_000
    for path in ("/api/trajectories", "/api/trajectories/preview"):
        r = server.http.post(path, content=deep, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and "nested too deeply" in r.json()["detail"], r.text
    r = server.http.post(
        "/api/trajectories", files={"file": ("deep.json", deep.encode(), "application/json")}
    )
    assert r.status_code == 422 and "nested too deeply" in r.json()["detail"]


def test_durations_are_capped_and_finite(server: Server) -> None:
    before = server.http.get("/api/trajectories").json()["count"]
    long = {"kind": "steps", "steps": [{"T_C": 35, "hold_s": 1e12}]}
    r = server.http.post("/api/trajectories", json=long)
    assert r.status_code == 422 and "limit is 86400 s" in r.json()["detail"], r.text
    huge = {"kind": "steps", "steps": [{"T_C": 35, "hold_s": 1e308}, {"T_C": 36, "hold_s": 1e308}]}
    r = server.http.post("/api/trajectories", json=huge)
    assert r.status_code == 422 and "not a finite" in r.json()["detail"], r.text
    assert server.http.post("/api/trajectories/preview", json=huge).status_code == 422
    assert server.http.get("/api/trajectories").json()["count"] == before


def test_csv_rows_are_capped_and_the_list_is_a_summary(server: Server) -> None:
    rows = "t_s,T_C\n" + "".join(f"{i},30\n" for i in range(101)) + "\n" * 1000
    r = server.http.post("/api/trajectories", files={"file": ("big.csv", rows.encode(), "text/csv")})
    assert r.status_code == 422 and "101 data rows; the limit is 100" in r.json()["detail"], r.text
    ok = "t_s,T_C\n" + "".join(f"{i * 10},30\n" for i in range(50))
    made = server.http.post("/api/trajectories", files={"file": ("ok.csv", ok.encode(), "text/csv")})
    assert made.status_code == 201
    listed = server.http.get("/api/trajectories").json()["data"]
    assert listed and all(set(t) == {"id", "created_s", "name", "kind", "duration_s"} for t in listed)
    full = server.http.get(f"/api/trajectories/{made.json()['id']}").json()
    assert full["spec"]["kind"] == "table" and full["preview"]["T_C"]


def test_the_token_on_a_server_that_has_one(token_server: Server) -> None:
    srv = token_server
    with raw(srv) as c:
        session = c.get("/api/session").json()
        assert session == {"token_required": True, "signed_in": False}
        assert c.patch("/api/gains", json={"paper": {"kp": 50}}).status_code == 401
        for scheme in ("Bearer", "bearer", "BEARER"):
            auth = {"Authorization": f"{scheme} {TOKEN}"}
            assert c.get("/api/session", headers=auth).json()["signed_in"] is True
            assert c.patch("/api/gains", json={"paper": {"kp": 50}}, headers=auth).status_code == 200
        assert (
            c.patch(
                "/api/gains", json={"paper": {"kp": 50}}, headers={"Authorization": "Bearer nope"}
            ).status_code
            == 401
        )
        # replay is gated (404 with the token: no such run; 401 without)
        assert c.post("/api/runs/1/replay", json={"speed": 1}).status_code == 401
        assert (
            c.post(
                "/api/runs/1/replay", json={"speed": 1}, headers={"Authorization": f"Bearer {TOKEN}"}
            ).status_code
            == 404
        )
        proof = {"X-SMA-Lab": "1"}  # back to live: the same gate (a bodyless change needs the proof too)
        assert c.delete("/api/view/replay", headers=proof).status_code == 401
        assert (
            c.delete("/api/view/replay", headers={**proof, "Authorization": f"Bearer {TOKEN}"}).status_code
            == 200
        )
        # a joint plan holds the server's one planner (a planned run waits for it): the token too
        r = c.post("/api/plans", json={"trajectory": {"kind": "steps", "steps": []}}, headers=proof)
        assert r.status_code == 401 and "Authorization" in r.text, r.text
        # preview is rate-limited: a burst of 3, then 0.5 a second
        codes = [c.post("/api/trajectories/preview", json=STEPS).status_code for _ in range(6)]
        assert codes[:3] == [200, 200, 200] and 429 in codes[3:], codes
    # the socket: watching needs no token; a wrong one is refused, the right one accepted
    with connect(srv.ws_url, open_timeout=30) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "status"
    assert ws_refused(srv.ws_url, subprotocols=["smalab", "bearer.wrong"])
    with connect(srv.ws_url, subprotocols=["smalab", f"bearer.{TOKEN}"], open_timeout=30) as ws:
        assert ws.subprotocol == "smalab"
        assert json.loads(ws.recv(timeout=30))["type"] == "status"
