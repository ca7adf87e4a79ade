"""Helpers for the browser tests: headless Chromium, world → canvas projection, waiting.

Chromium is Debian's (``/usr/bin/chromium``), driven by Playwright for Python with the
launch arguments of ``shared/VISER_NOTES.md``; ``playwright install`` is never run.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
VIEWPORT = {"width": 1280, "height": 800}
CANVAS = "canvas[data-engine]"
"""The three.js canvas of the scene (the charts are canvases too)."""
INSTALL_HINT = "headless Chromium not found at /usr/bin/chromium: install it with `apt-get install chromium`"


def browser_problem() -> str | None:
    """Why the browser tests cannot run here (None when they can)."""
    if not CHROMIUM.exists():
        return INSTALL_HINT
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright for Python is missing: pip install playwright (the tests use Debian's chromium)"
    return None


def require_browser() -> bool:
    return os.environ.get("PTER_LAB_REQUIRE_BROWSER", "") == "1"


def wait_until(pred: Callable[[], object], timeout: float = 10.0, interval: float = 0.05, what: str = "condition"):
    """Poll ``pred`` until it returns something truthy; returns it, or raises AssertionError."""
    t_end = time.monotonic() + timeout
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)


def open_page(browser, lab, *, known: set[int] | None = None, viewport: dict | None = None):
    """A new page on ``lab``; returns (page, client) once the client's camera is known."""
    page = browser.new_page(viewport=viewport or VIEWPORT)
    before = set(lab.server.get_clients()) if known is None else known
    page.goto(lab.url)
    page.wait_for_selector(CANVAS, timeout=60_000)  # a loaded 2-core machine takes its time

    def new_client():
        for cid, c in lab.server.get_clients().items():
            if cid not in before:
                try:
                    if c.camera.image_width > 0:
                        return c
                except AssertionError:  # camera not reported yet
                    pass
        return None

    client = wait_until(new_client, 20.0, what="the browser to connect")
    page.get_by_label("Law", exact=True).wait_for(timeout=60_000)
    wait_until(lambda: client.client_id in lab.hand.client_ids, 10.0, what="the hand gizmo of the client")
    return page, client


def text_input(page, label: str):
    """The text box labelled ``label`` (viser 1.1.1's text inputs do not carry their label's id)."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    return lab.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]").locator("input").first


def project(camera, point_world) -> tuple[float, float]:
    """Pixel (u, v) of a world point in the client's image (OpenCV camera: z forward, y down)."""
    import viser.transforms as tf

    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = R.T @ (np.asarray(point_world, dtype=float) - np.asarray(camera.position, dtype=float))
    f = 0.5 * camera.image_height / math.tan(0.5 * camera.fov)
    return 0.5 * camera.image_width + f * p[0] / p[2], 0.5 * camera.image_height + f * p[1] / p[2]


def to_page(page, camera, point_world) -> tuple[float, float]:
    """CSS page coordinates of a world point on the canvas."""
    box = page.locator(CANVAS).first.bounding_box()
    u, v = project(camera, point_world)
    return box["x"] + u * box["width"] / camera.image_width, box["y"] + v * box["height"] / camera.image_height


def inside_canvas(page, xy: tuple[float, float], margin: float = 10.0) -> bool:
    box = page.locator(CANVAS).first.bounding_box()
    return (box["x"] + margin <= xy[0] <= box["x"] + box["width"] - margin
            and box["y"] + margin <= xy[1] <= box["y"] + box["height"] - margin)  # fmt: skip


def dispatch(lab, message, client=None, *, client_id: int | None = None, timeout: float = 10.0) -> None:
    """Hand ``message`` to the lab's viser server as if a browser had sent it (no mock: viser's
    own dispatch on its event loop runs every registered handler, then the lab's callbacks).

    With ``client`` (a connected ``ClientHandle``) it goes through that connection as well, as a
    real browser's message does (gizmo and scene messages are handled per connection); with
    only ``client_id`` it reaches the server-wide handlers (the shared GUI, uploads).
    """
    import asyncio

    server = lab.server
    cid = client.client_id if client is not None else (client_id if client_id is not None else 10**6)

    async def both() -> None:
        await server.gui._websock_interface._handle_incoming_message(cid, message)
        if client is not None:
            await client._websock_connection._handle_incoming_message(cid, message)

    asyncio.run_coroutine_threadsafe(both(), server._event_loop).result(timeout)


PAGE_CAMERA = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.3, 1.2],
               "fov": 0.9, "near": 0.01, "far": 100.0, "image_height": 800, "image_width": 1280,
               "look_at": [0.0, 0.3, 0.0], "up_direction": [0.0, 1.0, 0.0]}
"""The camera a page reports as it opens (the values of a 1280×800 page looking at the plane)."""


class PageSocket:
    """A real websocket to the lab's viser server, speaking its wire protocol as a page does
    (no browser): frames sent are what a crafted page could send, and every message the server
    sends this connection (notifications, value updates) is decoded and kept in ``received``.

    Use as a context manager; a thread reads the server's frames (so the server never blocks
    on this connection) until it closes.
    """

    def __init__(self, url: str) -> None:
        import threading

        import viser
        from websockets.sync.client import connect

        self._ws = connect(url.replace("http://", "ws://"), subprotocols=[f"viser-v{viser.__version__}"],
                           max_size=None, open_timeout=30)  # fmt: skip
        self.received: list[dict] = []
        self.close_code: int | None = None
        self._reader = threading.Thread(target=self._read, name="test page socket", daemon=True)
        self._reader.start()
        self.send(PAGE_CAMERA)  # viser takes a connection for a client at its first camera message


    def _read(self) -> None:
        import msgspec
        import zstandard
        from websockets.exceptions import ConnectionClosed

        unzip = zstandard.ZstdDecompressor()
        try:
            for frame in self._ws:
                size, packed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
                window = msgspec.msgpack.decode(unzip.decompress(frame[16:16 + packed], max_output_size=size))
                self.received.extend(window["messages"])
        except ConnectionClosed:
            pass
        self.close_code = self._ws.close_code if self._ws.close_code is not None else -1

    def send(self, message: dict) -> None:
        """A message as a page sends it: a msgpack map with its ``type``."""
        import msgspec

        self._ws.send(msgspec.msgpack.encode(message))

    def send_frame(self, frame: bytes | str) -> None:
        """Any websocket frame (a ``str`` is sent as a text frame, which no page sends)."""
        self._ws.send(frame)

    @property
    def open(self) -> bool:
        return self.close_code is None

    def notifications(self) -> list[tuple[str, str]]:
        """(title, body) of every notification the server showed this page."""
        return [(m["props"]["title"], m["props"]["body"]) for m in list(self.received)
                if m.get("type") == "NotificationShowMessage"]  # fmt: skip

    def wait_notification(self, pattern: str, timeout: float = 10.0) -> tuple[str, str]:
        """The first notification whose ``title | body`` matches ``pattern`` (a regex)."""
        return wait_until(lambda: next((n for n in self.notifications() if re.search(pattern, " | ".join(n))), None),
                          timeout, what=f"a notification matching {pattern!r}")  # fmt: skip

    def values_sent(self, uuid: str) -> list[object]:
        """Every value the server sent this page for the input ``uuid`` (its state and updates)."""
        return [m["updates"]["value"] for m in list(self.received)
                if m.get("type") == "GuiUpdateMessage" and m.get("uuid") == uuid and "value" in m.get("updates", {})]

    def uuid_of(self, label: str, timeout: float = 20.0) -> str:
        """The uuid of the input labelled ``label``, as the server described it to this page."""
        def find():
            return next((m["uuid"] for m in list(self.received) if m.get("type", "").startswith("Gui")
                         and (m.get("props") or {}).get("label") == label), None)  # fmt: skip

        return wait_until(find, timeout, what=f"the input {label!r} in the page")

    def close(self) -> None:
        self._ws.close()
        self._reader.join(10.0)

    def __enter__(self) -> PageSocket:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def client_of(lab, known: set[int], timeout: float = 20.0):
    """The lab's ClientHandle of a connection made after ``known`` (the client ids before it)."""
    return wait_until(lambda: next((c for cid, c in lab.server.get_clients().items() if cid not in known), None),
                      timeout, what="the connection to be a client of the lab")  # fmt: skip
