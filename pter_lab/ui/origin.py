"""Which pages may open the lab's websocket: its own, and those named with ``--allow-origin``.

A browser lets any page open a websocket to any address, 127.0.0.1 included; it only tells the
server which page asks (the ``Origin`` header of the handshake). viser 1.1.1 accepts every
handshake, so any site the user visited while the lab ran could drive the hand, load files and
read the session. The lab's server therefore accepts a handshake only when

- it carries no ``Origin``: not a page (a browser always sends one), e.g. a script of the
  user's; a program on this machine can do what it likes with the lab's files anyway;
- its ``Origin`` is one named with ``--allow-origin`` (a reverse proxy, a forwarded port); or
- its ``Origin`` is ``http://`` and the address the request was sent to (the ``Host``
  header, port 80 when it names none, as for any ``ws://`` request: the lab's own page), and
  that address is an IP address, ``localhost`` (or a name under it) or this machine's own name. A domain name is
  not enough by itself: a stranger's DNS can point theirs at 127.0.0.1 after their page has
  loaded (DNS rebinding), and their page would then be "the lab's own". The lab serves no
  HTTPS, so an ``https://`` page is a proxy's (or another server's on the same host) and needs
  ``--allow-origin``.

Everything else is answered ``403 Forbidden`` before viser sees the connection (so is a
handshake with two ``Origin`` or two ``Host`` headers, which no browser sends), and the console
names the refused origin (each once, at most :data:`SAID_PER_WINDOW` a minute). The lab's page
and files are served with ``X-Frame-Options: DENY`` and :func:`page_csp`: another site cannot show
the lab in a frame of its own page (where the frame *is* the lab's page) and trick clicks into
it. A page address with a query (``/?websocket=…``, ``/?playbackPath=…``: viser's page would
connect to another server or play a file of a stranger's, whose script then runs as the lab's
page) is sent to ``/``.

The check wraps ``websockets.asyncio.server.serve`` while a :func:`checked` block starts a
viser server (viser calls it, with its own ``process_request``, as the server starts); servers
started elsewhere are not touched.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import http
import ipaddress
import re
import socket
import sys
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from urllib.parse import urlsplit

from pter_lab.errors import InputError
from pter_lab.ui.guard import Refusals

MAX_ORIGIN = 253 + 40
"""Longest origin (characters) taken from the command line or read from a handshake."""

MAX_SHOWN = 200
"""Characters of a refused origin shown on the console."""

SAID_PER_WINDOW = 10
SAID_WINDOW_S = 60.0
"""The console names each refused origin once, at most :data:`SAID_PER_WINDOW` of them every
:data:`SAID_WINDOW_S` seconds (a page that tries many names cannot fill the console; one not
named yet is named when it comes again in a later window)."""

_DEFAULT_PORT = {"http": 80, "https": 443}

_CSP = "frame-ancestors 'none'; connect-src 'self' blob: data:; object-src 'none'; base-uri 'none'"


def page_csp(index: Path | None = None) -> str:
    """The page's Content-Security-Policy: no frame of another site's page holds it; it opens
    connections to the lab only (viser's page loads its own wasm and images from ``data:`` and
    ``blob:`` URLs); and it runs viser's one inline script (by its SHA-256; ``'strict-dynamic'``
    lets that script load the rest) and no other, so that text slipping into the page as HTML
    runs nothing. ``'unsafe-eval'``: viser runs the lab's page script with ``new Function``.

    ``index``: the page viser serves (default: viser's ``client/build/index.html``); without one
    inline script there, no ``script-src`` is set.
    """
    if index is None:
        import viser

        index = Path(viser.__file__).parent / "client" / "build" / "index.html"
    try:
        bodies = re.findall(r"<script[^>]*>(.*?)</script>", index.read_text(encoding="utf-8"), re.S)
    except (OSError, UnicodeDecodeError):
        bodies = []
    if len(bodies) != 1:
        return _CSP
    digest = base64.b64encode(hashlib.sha256(bodies[0].encode("utf-8")).digest()).decode("ascii")
    return (f"{_CSP}; script-src 'sha256-{digest}' 'strict-dynamic' 'unsafe-eval' 'wasm-unsafe-eval'; "
            "worker-src 'self' blob:")


def _split(origin: str) -> tuple[str, str, int] | None:
    """``(scheme, host, port)`` of an origin ``scheme://host[:port]`` (lower case, the scheme's
    default port filled in), or None if it is not one (a path, a user, ``null``, another scheme)."""
    if not isinstance(origin, str) or len(origin) > MAX_ORIGIN or not origin.isascii():
        return None
    try:
        parts = urlsplit(origin)
        port = parts.port
    except ValueError:
        return None
    scheme = parts.scheme.lower()
    if (scheme not in _DEFAULT_PORT or not _is_host(parts.hostname) or parts.username is not None
            or parts.password is not None or parts.path not in ("", "/") or parts.query or parts.fragment
            or origin != origin.strip() or port == 0 or origin.endswith(":")):  # fmt: skip
        return None
    return scheme, parts.hostname.lower(), port if port is not None else _DEFAULT_PORT[scheme]


_LABEL = re.compile(r"(?!-)[a-z0-9_-]{1,63}(?<!-)")  # (``_``: a container's service name, e.g. pter_lab)


def _is_host(host: str | None) -> bool:
    """An IP address or a name of letters, digits, hyphens and underscores (no ``*``, spaces, escapes)."""
    if not host:
        return False
    name = host.lower().removesuffix(".")  # (``localhost.``: a name in its absolute form)
    return _is_address(host) or all(_LABEL.fullmatch(label) for label in name.split("."))


def _host_header(host: str, default_port: int) -> tuple[str, int] | None:
    """``(host, port)`` of a ``Host`` header (``name``, ``name:port``, ``[v6]:port``)."""
    if not isinstance(host, str) or not host or len(host) > MAX_ORIGIN or not host.isascii():
        return None
    try:
        parts = urlsplit("//" + host)
        port = parts.port
    except ValueError:
        return None
    if not _is_host(parts.hostname) or parts.path or parts.query or parts.fragment or parts.username is not None:
        return None
    return parts.hostname.lower(), port if port is not None else default_port


def _own_names(bound: str | None = None) -> frozenset[str]:
    """This machine's name and the name the lab was told to listen on (``--host`` NAME: the
    user chose it, and ``serve`` checked that it is this machine's); ``localhost`` and the
    names under it are :func:`_is_localhost`'s."""
    names = set()
    with contextlib.suppress(OSError):
        names.add(socket.gethostname().lower())
    if bound and not _is_address(bound.strip("[]")) and _is_host(bound):
        names.add(bound.lower())
    return frozenset(names)


def _is_localhost(host: str) -> bool:
    """``localhost``, ``localhost.`` or a name under it (``lab.localhost``): browsers resolve
    these to this machine themselves, never asking DNS, so no one can rebind them."""
    name = host.lower().removesuffix(".")
    return name == "localhost" or name.endswith(".localhost")


def _is_address(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def check_allowed(origins: Iterable[object] | None) -> tuple[str, ...]:
    """``--allow-origin`` values, each ``http(s)://host[:port]`` as a browser writes it.

    Raises:
        InputError: one that is not an origin (a path, a query, ``*``, another scheme).
    """
    if isinstance(origins, str):  # (one origin, not a sequence of them: its letters are no origins)
        origins = [origins]
    out = []
    for o in origins or ():
        if _split(o) is None:  # type: ignore[arg-type]
            expected = "an origin as a browser sends it: http://host or https://host:port, without a path"
            raise InputError("command line", "--allow-origin", repr(o)[:80], expected)
        out.append(str(o))
    return tuple(out)


class OriginPolicy:
    """Decides a handshake's ``Origin`` (see the module's docstring) and says refusals once.

    Args:
        allowed: origins admitted whatever the address (checked by :func:`check_allowed`).
        say: where a refusal is written (a line; default: the console's stderr).
        host: the ``--host`` the lab listens on; a name there is one of this machine's.
    """

    def __init__(self, allowed: Sequence[str] = (), say=None, host: str | None = None) -> None:
        self.allowed = frozenset(_split(o) for o in check_allowed(allowed))
        self.names = _own_names(host)
        self.refused = 0
        """Handshakes refused so far."""
        self._said: set[str] = set()
        self._naming = Refusals(SAID_PER_WINDOW, SAID_WINDOW_S)
        self.installed = False
        """Set when a viser server took this policy (:func:`checked`)."""
        self._lock = threading.Lock()
        self._say = say or (lambda line: print(line, file=sys.stderr, flush=True))

    def problem(self, origin: str | None, host: str | None) -> str | None:
        """Why a handshake with these ``Origin`` and ``Host`` headers is refused, or None."""
        if origin is None:
            return None
        page = _split(origin)
        if page is None:
            return "its Origin is no web page's address"
        if page in self.allowed:
            return None
        if page[0] != "http":  # the lab serves plain HTTP: an https page is a proxy's, or another server's
            return "an https page reaches the lab only through a proxy: add its origin with --allow-origin"
        sent_to = _host_header(host, 80) if host is not None else None  # (a ws:// request's default port)
        if sent_to is None or sent_to != page[1:]:
            return "the page is not the lab's own (its origin is not the address it connects to)"
        if not (_is_address(page[1]) or page[1] in self.names or _is_localhost(page[1])):
            return ("the page was reached by a name that is not this machine's; add it with "
                    "--allow-origin if it is yours")  # fmt: skip
        return None

    def process_request(self, connection, request):
        """A ``process_request`` for websockets: 403 for a refused websocket handshake (one
        with two ``Origin`` or ``Host`` headers too: a browser sends one of each), else None."""
        if not _is_upgrade(request):
            return None
        origins, hosts = request.headers.get_all("Origin"), request.headers.get_all("Host")
        origin = origins[0] if len(origins) == 1 else None
        if len(origins) > 1 or len(hosts) > 1:
            why, origin = "its handshake has more than one Origin or Host header", " | ".join(origins)
        else:
            why = self.problem(origin, hosts[0] if hosts else None)
        if why is None:
            return None
        shown = repr(origin[:MAX_SHOWN]) + ("…" if len(origin) > MAX_SHOWN else "") if origin else "(no Origin)"
        with self._lock:
            self.refused += 1
            say = shown not in self._said and self._naming.take()
            if say:
                if len(self._said) >= 10_000:
                    self._said.clear()
                self._said.add(shown)
        if say:
            self._say(f"pter-lab serve: refused a connection from a page at {shown}: {why} "
                      f"(further ones from it are not shown)")  # fmt: skip
        return connection.respond(http.HTTPStatus.FORBIDDEN,
                                  "pter-lab: this page may not connect to the lab: " + why + ".\n")  # fmt: skip


def _is_upgrade(request) -> bool:
    """A websocket handshake, in any spelling websockets might take for one (all are checked)."""
    return "websocket" in ",".join(request.headers.get_all("Upgrade")).lower()


_lock = threading.Lock()
_policy: OriginPolicy | None = None


def _chained(first, then):
    csp = page_csp()

    def process_request(connection, request):
        response = first(connection, request)
        if response is not None or then is None:
            return response
        if "?" in request.path and not _is_upgrade(request):
            # viser's page reads ?websocket= (another server) and ?playbackPath= (a .viser file,
            # a data: URL too) from its own address: a link could make it run a stranger's
            # messages, and their script, in the lab's origin, whose websocket is then "the lab's
            # own". The lab's page takes no query: it is sent to "/" (never to the path given:
            # "//evil.example" would leave the lab)
            response = connection.respond(http.HTTPStatus.SEE_OTHER, "")
            response.headers["Location"] = "/"
        else:
            try:
                response = then(connection, request)
            except OSError:  # (viser's file lookup: a name too long for the file system)
                response = connection.respond(http.HTTPStatus.NOT_FOUND, "NOT FOUND")
        if response is not None:  # no other site may frame the lab (clickjacking) or point its page elsewhere
            response.headers["X-Frame-Options"] = "DENY"
            response.headers["Content-Security-Policy"] = csp
        return response

    return process_request


@contextlib.contextmanager
def checked(policy: OriginPolicy) -> Iterator[OriginPolicy]:
    """Within this block, a websockets server started by viser checks every handshake with
    ``policy`` before viser's own ``process_request`` (which serves the page's files).

    One block at a time (a lock): viser starts its server, and calls ``serve``, before its
    constructor returns, so the server made inside the block is the one that gets ``policy``.
    """
    import websockets.asyncio.server as ws_server

    global _policy
    with _lock:
        original = ws_server.serve

        class serve(original):  # type: ignore[misc, valid-type]
            def __init__(self, handler, *args, process_request=None, **kwargs):
                p = _policy
                if p is not None and getattr(handler, "__module__", "").startswith("viser."):
                    process_request = _chained(p.process_request, process_request)
                    p.installed = True
                super().__init__(handler, *args, process_request=process_request, **kwargs)

        ws_server.serve, _policy = serve, policy
        try:
            yield policy
        finally:
            ws_server.serve, _policy = original, None


__all__ = ["MAX_ORIGIN", "MAX_SHOWN", "OriginPolicy", "check_allowed", "checked"]
