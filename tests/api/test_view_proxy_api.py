"""The 3D view behind the API's port (issue 13 §2): viser listens on loopback only, whatever the
API is bound to; /view/ and its socket are proxied behind the same Host/Origin guard and, on a
server with a token, the token (header, `bearer.<token>` subprotocol, or the sign-in's cookie).
Real `smalab serve`, real httpx and websockets clients, viser's own subprotocol."""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator

import httpx
import pytest
import viser
from websockets.sync.client import connect

from tests.server import Server, free_port

TOKEN = "view-proxy-token-0123456789"
VISER = f"viser-v{viser.__version__}"
EVIL = "http://evil.example:8765"


def non_loopback_address() -> str | None:
    """One of this machine's own IPv4 addresses that is not loopback (None if it has none)."""
    found: set[str] = set()
    with contextlib.suppress(OSError):
        found |= {str(a[4][0]) for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
    for target in ("192.0.2.1", "10.255.255.255", "172.16.255.255", "192.168.255.255"):
        with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect((target, 9))  # UDP: no packet is sent, only a route chosen
            found.add(s.getsockname()[0])
    return next((a for a in sorted(found) if not a.startswith("127.") and a != "0.0.0.0"), None)


def reachable(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=5):
            return True
    except OSError:
        return False


def view_url(server: Server) -> str:
    return server.ws_url.replace("/ws/telemetry", "/view")


def first_message(url: str, **kw: object) -> bytes | str | None:
    """viser's first message on the proxied socket, or None when the server refuses it."""
    protocols = kw.pop("subprotocols", [VISER])
    try:
        with connect(url, open_timeout=30, subprotocols=protocols, max_size=2**26, **kw) as ws:  # type: ignore[arg-type]
            assert ws.subprotocol == VISER  # viser's own protocol, passed on
            return ws.recv(timeout=30)
    except Exception:  # refused at the handshake (403) or closed right after
        return None


@pytest.fixture(scope="module")
def wide(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """Bound to every interface, with a token (as under docker-compose)."""
    with Server(tmp_path_factory.mktemp("wide"), speed=5.0, host="0.0.0.0", SMALAB_AUTH_TOKEN=TOKEN) as srv:
        yield srv


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """On loopback without a token: the view needs no sign-in, still the Host/Origin guard.
    viser's port from the command line (--view-port), over the environment's."""
    with Server(tmp_path_factory.mktemp("local"), speed=5.0, args=("--view-port", str(free_port()))) as srv:
        yield srv


def test_the_view_port_is_on_loopback_only_when_served_beyond_it(wide: Server) -> None:
    address = non_loopback_address()
    if address is None:
        pytest.skip("this machine has no address but loopback")
    viser_port = int(wide.env["SMALAB_VISER_PORT"])
    assert reachable("127.0.0.1", viser_port)  # viser runs, on loopback
    assert not reachable(address, viser_port)  # ... and nowhere else
    assert reachable(address, wide.port)  # while the API is served there
    with httpx.Client(base_url=f"http://{address}:{wide.port}", timeout=30) as c:
        assert c.get("/api/health").json()["viser_url"] == "/view/"
        assert c.get("/view/").status_code == 401  # the view itself needs the token
        page = c.get("/view/", headers={"Authorization": f"Bearer {TOKEN}"})
        assert page.status_code == 200 and "<title>Viser</title>" in page.text
    assert first_message(f"ws://{address}:{wide.port}/view", subprotocols=[VISER, f"bearer.{TOKEN}"])


def test_viser_s_own_port_answers_only_the_proxy(local: Server) -> None:
    """Loopback is no protection from this machine's browser tabs (a WebSocket needs no CORS)
    nor its programs: viser's own port refuses whatever lacks the proxy's secret header."""
    port = int(local.args[local.args.index("--view-port") + 1])
    r = httpx.get(f"http://127.0.0.1:{port}/", timeout=30)
    assert r.status_code == 403 and "/view/" in r.text
    direct = f"ws://127.0.0.1:{port}/"
    assert first_message(direct) is None
    assert first_message(direct, origin=f"http://127.0.0.1:{port}") is None
    assert first_message(view_url(local), origin=local.url)  # the proxy still gets through


def test_the_proxied_page_needs_the_token_or_the_sign_in_cookie(wide: Server) -> None:
    with httpx.Client(base_url=wide.url, timeout=30) as c:
        r = c.get("/view/")
        assert r.status_code == 401 and "sign in" in r.json()["detail"]
        assert c.get("/view/", headers={"Authorization": "Bearer not-the-token"}).status_code == 401
        assert c.get("/view", follow_redirects=False).headers["location"] == "/view/"
        page = c.get("/view/", headers={"Authorization": f"Bearer {TOKEN}", "Accept-Encoding": "gzip"})
        assert page.status_code == 200 and page.headers["content-encoding"] == "gzip"
        assert "<title>Viser</title>" in page.text  # httpx decodes: viser's own page, as it sent it
        assert page.headers["x-frame-options"] == "SAMEORIGIN"  # no other site frames it
        plain = c.get("/view/", headers={"Authorization": f"Bearer {TOKEN}", "Accept-Encoding": "identity"})
        assert (
            plain.headers.get("content-encoding", "identity") == "identity" and "<title>Viser" in plain.text
        )
        assert c.get("/view/no-such-file.js", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 404

        # sign-in: a wrong token is refused in words and sets nothing
        wrong = c.post("/api/session", headers={"Authorization": "Bearer not-the-token"})
        assert wrong.status_code == 401 and "wrong token" in wrong.json()["detail"]
        assert not c.cookies
        signed = c.post("/api/session", headers={"Authorization": f"Bearer {TOKEN}"})
        assert signed.status_code == 200 and signed.json() == {"token_required": True, "signed_in": True}
        cookie = signed.headers["set-cookie"]
        assert "HttpOnly" in cookie and "SameSite=strict" in cookie and "Path=/view" in cookie
        assert TOKEN not in cookie  # an HMAC of it, for the view only
        assert c.get("/view/").status_code == 200  # the cookie (httpx keeps it) lets the view in
        # ... and nothing else: a change with only the cookie is still refused
        assert c.patch("/api/gains", json={"paper": {"kp": 50}}).status_code == 401
        c.delete("/api/session", headers={"X-SMA-Lab": "tests"})  # sign-out forgets it
        assert c.get("/view/").status_code == 401


def test_the_proxied_socket_refuses_a_wrong_host_origin_or_token(wide: Server) -> None:
    url = view_url(wide)
    good = [VISER, f"bearer.{TOKEN}"]
    assert first_message(url) is None  # no token
    assert first_message(url, subprotocols=[VISER, "bearer.wrong"]) is None
    assert first_message(url, additional_headers={"Cookie": f"smalab_view_{wide.port}=0123"}) is None
    assert first_message(url, subprotocols=good, origin=EVIL) is None
    assert first_message(url, subprotocols=good, additional_headers={"Host": "evil.example:8765"}) is None
    # the right token, as a subprotocol or as the sign-in's cookie: viser's scene comes through
    assert first_message(url, subprotocols=good, origin=wide.url)
    cookie = httpx.post(
        f"{wide.url}/api/session", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30
    ).cookies[f"smalab_view_{wide.port}"]
    got = first_message(url, additional_headers={"Cookie": f"smalab_view_{wide.port}={cookie}"})
    assert isinstance(got, bytes) and len(got) > 0  # msgpack, as viser sends it


def test_on_loopback_without_a_token_the_view_is_open_but_guarded(local: Server) -> None:
    url = view_url(local)
    cli_port = int(local.args[local.args.index("--view-port") + 1])
    assert reachable("127.0.0.1", cli_port)  # the command line's port, not SMALAB_VISER_PORT's
    assert not reachable("127.0.0.1", int(local.env["SMALAB_VISER_PORT"]))
    with httpx.Client(base_url=local.url, timeout=30) as c:
        assert c.get("/view/").status_code == 200
        assert c.get("/view/", headers={"Host": "evil.example:8765"}).status_code == 403
        session = c.post("/api/session", headers={"X-SMA-Lab": "tests"})
        assert session.json() == {"token_required": False, "signed_in": True}
    assert first_message(url, origin=local.url)
    assert first_message(url, origin=EVIL) is None
    assert first_message(url, additional_headers={"Host": "evil.example:8765"}) is None
