"""Which pages may open the lab's websocket (:mod:`pter_lab.ui.origin`).

A browser lets any page open ``ws://127.0.0.1:PORT`` and names the page in the handshake's
``Origin``. The lab takes the handshakes of its own page (Origin = the address connected to,
when that is an IP address, ``localhost`` or this machine's name), of origins given with
``--allow-origin``, and of clients that are no page (no Origin); every other one is answered
403 before viser makes a client of it. Checked with the pure policy, with raw handshakes to a
real lab, with the command line, and with a real Chromium page of another origin.
"""

from __future__ import annotations

import http.server
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from pter_lab.errors import InputError
from pter_lab.ui.origin import OriginPolicy, check_allowed
from tests.ui_helpers import PageSocket, client_of, wait_until

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.mark.parametrize(("origin", "host"), [
    (None, "127.0.0.1:8080"),  # no page: a script of the user's
    ("http://127.0.0.1:8080", "127.0.0.1:8080"),
    ("HTTP://LOCALHOST:8080", "localhost:8080"),  # case does not matter
    ("http://[::1]:8080", "[::1]:8080"),
    ("http://192.168.1.20:8080", "192.168.1.20:8080"),  # an address: no name to rebind
    ("http://127.0.0.1", "127.0.0.1:80"),  # the default port 80, written or not
    ("http://127.0.0.1:80", "127.0.0.1"),
    ("http://10.0.0.1:8080/", "10.0.0.1:8080"),
])  # fmt: skip
def test_the_labs_own_page_is_taken(origin, host):
    assert OriginPolicy().problem(origin, host) is None


@pytest.mark.parametrize(("origin", "host", "why"), [
    ("http://evil.example", "127.0.0.1:8080", "not the lab's own"),
    ("http://127.0.0.1:8081", "127.0.0.1:8080", "not the lab's own"),  # another port is another origin
    ("https://127.0.0.1:8080", "127.0.0.1:8080", "only through a proxy"),  # the lab serves no https
    ("https://127.0.0.1", "127.0.0.1", "only through a proxy"),  # an https page on 443 of this host
    ("http://127.0.0.1:8999", "127.0.0.1", "not the lab's own"),  # Host without a port is port 80
    ("http://localhost:3000", "localhost", "not the lab's own"),
    ("http://evil.example:8080", "evil.example:8080", "not this machine's"),  # DNS rebinding
    ("null", "127.0.0.1:8080", "no web page's address"),  # a sandboxed frame, a file:// page
    ("file://", "127.0.0.1:8080", "no web page's address"),
    ("http://127.0.0.1:8080/x", "127.0.0.1:8080", "no web page's address"),
    ("http://user@127.0.0.1:8080", "127.0.0.1:8080", "no web page's address"),
    ("http://127.0.0.1:99999", "127.0.0.1:8080", "no web page's address"),
    ("http://127.0.0.1:8080", None, "not the lab's own"),  # no Host to compare with
    ("http://127.0.0.1:8080", "127.0.0.1:8080/path", "not the lab's own"),
    ("http://\u00e9vil.example", "127.0.0.1:8080", "no web page's address"),
    ("http://" + "a" * 400, "127.0.0.1:8080", "no web page's address"),
])  # fmt: skip
def test_other_pages_are_refused_with_a_reason(origin, host, why):
    got = OriginPolicy().problem(origin, host)
    assert got is not None and why in got


def test_allowed_origins_are_taken_from_any_address_and_checked_as_origins():
    policy = OriginPolicy(["https://lab.example.org", "http://proxy.example:9000"])
    assert policy.problem("https://lab.example.org", "127.0.0.1:8080") is None
    assert policy.problem("https://LAB.example.org:443", "127.0.0.1:8080") is None
    assert policy.problem("http://proxy.example:9000", "proxy.example:9000") is None
    assert policy.problem("http://lab.example.org", "127.0.0.1:8080") is not None  # http is not https
    assert policy.problem("http://proxy.example:9001", "proxy.example:9001") is not None
    for bad in ("*", "lab.example.org", "https://lab.example.org/lab", "ftp://x", "http://x?y", "", "null",
                "http://*", "http://*.example.org", "http://a b", "http://%65vil.com", "http://x:0", "https://h:",
                " http://x", "http://x\n", "http://-x.org", "http://\u00e9t\u00e9.fr"):
        with pytest.raises(InputError) as err:
            check_allowed([bad])
        assert err.value.field == "--allow-origin" and "http://host" in str(err.value)
    assert check_allowed(None) == () and check_allowed(["http://a.b"]) == ("http://a.b",)


def test_this_machines_own_name_and_the_name_it_listens_on_are_taken():
    name = socket.gethostname().lower()
    assert OriginPolicy().problem(f"http://{name}:8080", f"{name}:8080") is None
    # serve --host NAME prints http://NAME:PORT/: a name of /etc/hosts, say, that the user chose
    assert OriginPolicy().problem("http://labhost:8080", "labhost:8080") is not None
    assert OriginPolicy(host="LabHost").problem("http://labhost:8080", "labhost:8080") is None
    for host in ("0.0.0.0", "::", "127.0.0.1"):  # an address adds no name
        assert OriginPolicy(host=host).names == OriginPolicy().names
    for name in ("localhost.", "lab.localhost", "LAB.localhost."):  # browsers resolve these themselves
        assert OriginPolicy().problem(f"http://{name}:8080", f"{name}:8080") is None, name
    assert "not this machine's" in OriginPolicy().problem("http://localhost.evil.example:8080",
                                                          "localhost.evil.example:8080")  # fmt: skip


def test_allowed_origins_take_underscores_and_one_origin_given_as_text():
    assert check_allowed("http://pter_lab:8080") == ("http://pter_lab:8080",)  # a container's service name
    assert OriginPolicy("http://pter_lab:8080").problem("http://pter_lab:8080", "127.0.0.1:8080") is None


def test_a_viser_that_does_not_take_the_check_stops_the_lab_from_starting(monkeypatch, paths_dir):
    import contextlib

    import pter_lab.ui.app as app

    monkeypatch.setattr(app, "origin_checked", lambda policy: contextlib.nullcontext(policy))
    with pytest.raises(RuntimeError, match="did not take the page-origin check"):
        app.Lab(port=0, law="free", paths_dir=paths_dir)


class _Request:
    def __init__(self, **headers) -> None:
        from websockets.datastructures import Headers

        self.headers = Headers()
        for name, values in headers.items():
            for v in values if isinstance(values, list) else [values]:
                self.headers[name] = v


class _Connection:
    def respond(self, status, text):
        return (status, text)


def test_the_console_names_each_refused_origin_once_and_a_few_a_minute():
    import pter_lab.ui.origin as origin

    lines: list[str] = []
    policy = OriginPolicy(say=lines.append)
    for i in range(15):
        status, _ = policy.process_request(_Connection(), _Request(Upgrade="websocket", Host="127.0.0.1:8080",
                                                                   Origin=f"http://evil{i}.example"))  # fmt: skip
        assert status == 403
    assert len(lines) == origin.SAID_PER_WINDOW and policy.refused == 15
    policy.process_request(_Connection(), _Request(Upgrade="websocket", Host="h:1", Origin="http://evil0.example"))
    assert len(lines) == origin.SAID_PER_WINDOW
    policy._naming.window_start -= origin.SAID_WINDOW_S  # a minute later: one not named yet is named when it comes
    for i in (0, 14):
        policy.process_request(_Connection(), _Request(Upgrade="websocket", Host="h:1", Origin=f"http://evil{i}.example"))
    assert len(lines) == origin.SAID_PER_WINDOW + 1 and "evil14" in lines[-1]
    long = "http://" + "a" * 5000 + ".example"  # shortened, then quoted
    policy.process_request(_Connection(), _Request(Upgrade="websocket", Host="h:1", Origin=long))
    assert len(lines[-1]) < 600 and "'…" in lines[-1]


def test_two_origin_or_host_headers_are_refused_and_a_plain_request_is_not_looked_at():
    policy = OriginPolicy(say=lambda line: None)
    own = {"Upgrade": "websocket", "Host": "127.0.0.1:8080", "Origin": "http://127.0.0.1:8080"}
    assert policy.process_request(_Connection(), _Request(**own)) is None
    for twice in ({"Origin": ["http://127.0.0.1:8080", "http://evil.example"]}, {"Host": ["127.0.0.1:8080"] * 2}):
        status, text = policy.process_request(_Connection(), _Request(**{**own, **twice}))
        assert status == 403 and "more than one Origin or Host" in text
    assert policy.process_request(_Connection(), _Request(Host="h", Origin="http://evil.example")) is None
    assert policy.process_request(_Connection(), _Request(Upgrade=["h2c", "WebSocket"], Host="h",
                                                          Origin="http://evil.example"))[0] == 403  # fmt: skip


def _handshake(port: int, origin: str | None, host: str | None = None, extra: str = "") -> tuple[str, str]:
    """A websocket handshake as a browser sends it; returns (status line, body)."""
    req = (f"GET / HTTP/1.1\r\nHost: {host or f'127.0.0.1:{port}'}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
           "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
           "Sec-WebSocket-Protocol: viser-v1.1.1\r\n" + extra)  # fmt: skip
    if origin is not None:
        req += f"Origin: {origin}\r\n"
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall((req + "\r\n").encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        if b" 403 " in head.split(b"\r\n")[0]:
            s.settimeout(2)
            try:
                while chunk := s.recv(4096):
                    body += chunk
            except TimeoutError:
                pass
            return head.split(b"\r\n")[0].decode(), body.decode()
    # past a 101 the server may already have sent websocket frames (binary) in the same read
    return head.split(b"\r\n")[0].decode(), ""


def test_a_foreign_page_is_refused_before_viser_makes_a_client_of_it(make_lab, capfd):
    lab = make_lab()
    port = lab.port
    before = set(lab.server.get_clients())
    for origin, host in [("http://evil.example", None), (f"http://127.0.0.1:{port + 1}", None),
                         (f"http://rebound.example:{port}", f"rebound.example:{port}"), ("null", None)]:  # fmt: skip
        status, body = _handshake(port, origin, host)
        assert status == "HTTP/1.1 403 Forbidden", (origin, status)
        assert "may not connect to the lab" in body
    for _ in range(3):  # a page that keeps retrying is named once
        assert _handshake(port, "http://evil.example")[0].endswith("403 Forbidden")
    assert lab.origins.refused == 7
    time.sleep(0.5)
    assert set(lab.server.get_clients()) == before and set(lab.hand.client_ids) <= before
    err = capfd.readouterr().err
    assert err.count("refused a connection from a page at 'http://evil.example'") == 1
    assert "rebound.example" in err and "--allow-origin" in err
    # the lab's own page, an allowed-less script, and a real client are still taken
    assert _handshake(port, f"http://127.0.0.1:{port}")[0] == "HTTP/1.1 101 Switching Protocols"
    assert _handshake(port, f"http://localhost:{port}", f"localhost:{port}")[0].endswith("101 Switching Protocols")
    with PageSocket(lab.url) as page:
        client = client_of(lab, before)
        wait_until(lambda: client.client_id in lab.hand.client_ids, 10.0, what="the lab to take the page")
        assert page.open
    assert lab.origins.refused == 7
    # two Origin headers: refused (no traceback, no 500)
    twice = _handshake(port, "http://evil.example", extra=f"Origin: http://127.0.0.1:{port}\r\n")
    assert twice[0].endswith("403 Forbidden")
    assert "Traceback" not in capfd.readouterr().err
    # a plain page load (no websocket) is served whatever its Origin (static files), never in another's frame
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: http://evil.example\r\n\r\n".encode())
        head = s.recv(4096)
        assert head.startswith(b"HTTP/1.1 200")
        assert b"X-Frame-Options: DENY" in head and b"frame-ancestors 'none'" in head


def test_a_websockets_client_with_a_foreign_origin_gets_403(make_lab):
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    lab = make_lab(allow_origins=["http://proxy.example:9000"])
    url = lab.url.replace("http://", "ws://")
    with pytest.raises(InvalidStatus) as err:
        connect(url, origin="http://evil.example", subprotocols=[f"viser-v{viser.__version__}"], open_timeout=20)
    assert err.value.response.status_code == 403
    with connect(url, origin="http://proxy.example:9000", subprotocols=[f"viser-v{viser.__version__}"],
                 open_timeout=20) as ws:  # fmt: skip
        assert ws.protocol.state.name == "OPEN"


def test_serve_refuses_a_bad_allow_origin_at_once():
    proc = subprocess.run([sys.executable, "-m", "pter_lab.cli", "serve", "--port", "0", "--allow-origin",
                           "https://lab.example.org/lab"], cwd=REPO, env=ENV, capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "--allow-origin" in proc.stderr and "'https://lab.example.org/lab'" in proc.stderr
    assert "without a path" in proc.stderr and "Traceback" not in proc.stderr


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@pytest.mark.browser
def test_a_page_of_another_origin_in_chromium_cannot_open_the_labs_websocket(make_lab, browser, page_on, tmp_path):
    """A real page served from another port (another origin, as any site the user visits) opens
    ``new WebSocket`` to the lab: it never opens, and the lab gains no client; the lab's own page,
    opened in the same browser afterwards, connects."""
    import viser

    lab = make_lab()
    (tmp_path / "elsewhere.html").write_text(
        "<!doctype html><script>window.result = new Promise(done => {"
        f"const ws = new WebSocket('ws://127.0.0.1:{lab.port}/', ['viser-v{viser.__version__}']);"
        "ws.onopen = () => done('open'); ws.onclose = e => done('closed ' + e.code);"
        "setTimeout(() => done('no answer'), 15000); });</script>", encoding="utf-8")  # fmt: skip
    site = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                           lambda *a, **kw: _Quiet(*a, directory=str(tmp_path), **kw))  # fmt: skip
    threading.Thread(target=site.serve_forever, name="another origin", daemon=True).start()
    before = set(lab.server.get_clients())
    other = browser.new_page()
    try:
        other.goto(f"http://127.0.0.1:{site.server_address[1]}/elsewhere.html")
        assert other.evaluate("window.result") == "closed 1006"  # the handshake failed: never open
        assert lab.origins.refused == 1
        assert set(lab.server.get_clients()) == before
        _, client = page_on(lab)
        assert client.client_id not in before and lab.origins.refused == 1
    finally:
        other.close()
        site.shutdown()


def test_a_page_address_with_a_query_is_sent_to_the_bare_page(make_lab):
    """viser's page takes ?websocket= and ?playbackPath= from its address (another server, a
    stranger's file); the lab's page takes no query: 303 to "/" (never to the path given)."""
    lab = make_lab()
    for path in ("/?playbackPath=data:x", "/index.html?websocket=ws://e.example:1", "//evil.example?x=1"):
        with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as s:
            s.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{lab.port}\r\n\r\n".encode())
            head = s.recv(4096).split(b"\r\n\r\n")[0].decode()
        assert head.startswith("HTTP/1.1 303") and "\r\nLocation: /\r\n" in head, (path, head)
        assert "connect-src 'self' blob: data:" in head and "X-Frame-Options: DENY" in head
    with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as s:  # too long a name: 404, not 500
        s.sendall(f"GET /{'a' * 300} HTTP/1.1\r\nHost: 127.0.0.1:{lab.port}\r\n\r\n".encode())
        assert s.recv(64).startswith(b"HTTP/1.1 404")


@pytest.mark.browser
def test_a_link_that_points_the_labs_page_at_a_strangers_file_runs_nothing(make_lab, browser, tmp_path):
    """A foreign page sends the tab to the lab's page with ?playbackPath=data:… holding a
    stranger's script (viser's page would play it in the lab's origin, where its websocket is
    the lab's own): the lab sends the tab to "/", and the script never runs."""
    import base64

    import viser
    from viser import _messages

    lab = make_lab()
    js = (f"window.__pwn = 'ran'; const ws = new WebSocket('ws://127.0.0.1:{lab.port}/', "
          f"['viser-v{viser.__version__}']); ws.onopen = () => {{ window.__pwn = 'open'; }};")  # fmt: skip
    maker = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        rec = maker.get_scene_serializer()
        maker._websock_server.queue_message(_messages.RunJavascriptMessage(source=js))
        rec.insert_sleep(0.5)
        data = base64.b64encode(rec.serialize()).decode()
    finally:
        maker.stop()
    (tmp_path / "link.html").write_text(
        f"<script>location.href = 'http://127.0.0.1:{lab.port}/?playbackPath=' + "
        f"encodeURIComponent('data:application/octet-stream;base64,{data}');</script>", encoding="utf-8")  # fmt: skip
    site = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                           lambda *a, **kw: _Quiet(*a, directory=str(tmp_path), **kw))  # fmt: skip
    threading.Thread(target=site.serve_forever, name="a stranger's site", daemon=True).start()
    page = browser.new_page()
    try:
        page.goto(f"http://127.0.0.1:{site.server_address[1]}/link.html")
        page.wait_for_url(lab.url, timeout=20_000)  # sent to the bare page
        page.get_by_text("Connected").first.wait_for(timeout=20_000)  # the lab's own page, connected
        time.sleep(2.0)
        assert page.evaluate("window.__pwn || null") is None
    finally:
        page.close()
        site.shutdown()


_FRAME = ("<iframe srcdoc=\"<img src=x onerror=&quot;top.document.title='PWNED'&quot;>\"></iframe>")
"""Raw HTML whose frame's script would run in the lab's origin (React runs no handler written
into the markdown itself; a srcdoc frame is a document of its own, of the lab's origin)."""


@pytest.mark.browser
def test_a_file_name_holding_carriage_returns_stays_in_its_code_span(make_lab, browser, tmp_path):
    """``\r\r`` ended the code span a replayed file is named in (markdown ends a line at
    ``\r``), and the rest of the name was raw HTML: a frame whose script ran in the lab's origin."""
    import shutil

    f = tmp_path / ("r\r\r" + _FRAME.replace("/", "") + ".yaml")
    shutil.copy(REPO / "scenarios" / "free_drag.yaml", f)
    text = f.read_text().replace("path: ../paths/", f"path: {REPO / 'paths'}/")
    f.write_text(text)
    lab = make_lab(replay=f)
    page = browser.new_page()
    try:
        page.goto(lab.url)
        page.get_by_text("replaying").first.wait_for(timeout=30_000)
        time.sleep(2.0)
        assert page.title() != "PWNED" and page.locator("iframe").count() == 0
        assert "\r" not in lab.replay.info.content
    finally:
        page.close()


@pytest.mark.browser
def test_html_that_slips_into_the_page_runs_no_script(make_lab, page_on):
    """Defence in depth: the page's CSP runs viser's own script only, so raw HTML put into the
    panel (here by the server itself, as an escaping slip would) runs nothing; the page's own
    script (its frame-rate readout, sent with viser's RunJavascript) still runs."""
    from pter_lab.ui.origin import page_csp

    assert "script-src 'sha256-" in page_csp() and "'strict-dynamic'" in page_csp()
    lab = make_lab()
    page, _ = page_on(lab)
    lab.panel.law_doc.content = "SLIP " + _FRAME
    page.get_by_text("SLIP").first.wait_for(timeout=10_000)
    time.sleep(2.0)
    assert page.title() != "PWNED"
    wait_until(lambda: lab.panel.slowest_page_fps() is not None, 20.0, what="the page's own script to report its fps")
