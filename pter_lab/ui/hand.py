"""The virtual hand: grab the handle itself, or a planar gizmo; one hand at a time.

The main way to move the hand is to press on the handle sphere and drag it
(:meth:`Hand.attach_handle`: viser's mesh drag on the shared handle node; a left-drag on a
node never orbits the camera). The pointer's position is where the camera ray through it
meets the plane z = 0, less the grab offset (the handle does not jump to the pointer).
Each connected browser also gets its own transform gizmo (XY translation only, no rotation)
in its own scene: its arrows move the target along x or y only, its square freely.

Grabbing either makes that browser the holder of the hand (the last one to grab holds it);
while it drags, the dragged position is sent as the live hand target
(``session.set_live_target``, smoothed into the 1 kHz loop); on release (phase ``"end"``)
the hand lets go and the gizmo snaps back to the handle. A browser that closes mid-drag
releases the hand. Gizmos nobody is dragging follow the handle.

The drag callbacks are ``async`` so that viser runs them in order on its event loop (plain
callbacks run in a thread pool, where an ``"end"`` could overtake the last ``"update"``).

A dragged position is checked before it becomes a target (:func:`pter_lab.ui.guard.hand_target`):
a position that is not two finite numbers within a few metres of the base (NaN, inf, 1e308,
from a broken or hostile client) is refused, the target keeps its last good value and
``on_reject`` tells that browser; the physics never sees it.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from pter_lab.errors import InputError
from pter_lab.ui.draw import ray_to_plane
from pter_lab.ui.guard import hand_target

GIZMO_SCALE = 0.09
"""Size of the gizmo (m): its XY plane handle sits about 0.28·scale from its centre."""


@dataclass
class _ClientHand:
    gizmo: viser.TransformControlsHandle
    dragging: bool = False
    last_pos: tuple[float, float] | None = None
    grab_offset: tuple[float, float] = (0.0, 0.0)
    """Handle centre minus the grab point on the plane, for a drag of the handle itself."""


class Hand:
    """Routes gizmo drags of every browser to the session, one holder at a time.

    Args:
        post: ``set_target(xy)`` of the physics (:class:`~pter_lab.ui.physics_process.PhysicsProcess`):
            moves the live hand target, or releases it with None.
        on_event: optional callback ``(kind, client)`` for ``"grab"`` / ``"release"`` (e.g. to
            warn that a playing script ignores the live hand).
        on_reject: optional callback ``(client_id, message)`` for a refused gizmo position.
    """

    def __init__(self, post: Callable, on_event: Callable | None = None,
                 on_reject: Callable[[int, str], None] | None = None) -> None:  # fmt: skip
        self._post = post
        self._on_event = on_event
        self._on_reject = on_reject
        self._lock = threading.Lock()
        self._clients: dict[int, _ClientHand] = {}
        self.holder: int | None = None
        """Client id holding the hand, or None."""
        self.grabs = 0
        self.releases = 0
        self.refused = 0
        """Dragged positions refused (not finite, or absurdly far)."""
        self.handle_drags = 0
        """Drags of the handle sphere started (for tests)."""
        self._handle_xy: tuple[float, float] = (0.0, 0.0)

    # -- clients ------------------------------------------------------------------------------------
    def add_client(self, client: viser.ClientHandle, at: tuple[float, float]) -> None:
        g = client.scene.add_transform_controls(
            "/hand_gizmo", scale=GIZMO_SCALE, line_width=3.0, active_axes=(True, True, False), disable_rotations=True,
            depth_test=False, position=(at[0], at[1], 0.01),
        )  # fmt: skip
        cid = client.client_id

        @g.on_update
        async def _(event: viser.TransformControlsEvent) -> None:
            self._gizmo_event(cid, event.phase, event.target.position)

        with self._lock:
            self._clients[cid] = _ClientHand(g, last_pos=at)

    def attach_handle(self, node) -> None:
        """Let every browser drag the handle sphere ``node`` (a scene mesh) to move the hand."""

        @node.on_drag("left")
        async def _(event) -> None:
            self._handle_drag(event)

    def remove_client(self, client_id: int) -> None:
        """A browser left: forget its gizmo; if it held the hand, let go."""
        with self._lock:
            self._clients.pop(client_id, None)
            held = self.holder == client_id
            if held:
                self.holder = None
        if held:
            self._release()

    @property
    def client_ids(self) -> list[int]:
        with self._lock:
            return list(self._clients)

    def dragging(self, client_id: int) -> bool:
        with self._lock:
            c = self._clients.get(client_id)
            return bool(c and c.dragging)

    # -- events -------------------------------------------------------------------------------------
    def _handle_drag(self, event) -> None:
        """A drag of the handle sphere: the camera ray through the pointer, met with z = 0."""
        cid = event.client_id
        try:
            origin = np.asarray(event.client.camera.position, dtype=np.float64)
            end = np.asarray(event.end_position, dtype=np.float64)
            hit = ray_to_plane(origin, end - origin) if np.all(np.isfinite(origin)) else None
        except (AssertionError, TypeError, ValueError):  # camera not reported, or a malformed event
            hit = None
        xy = (math.nan, math.nan) if hit is None else hit
        with self._lock:
            c = self._clients.get(cid)
            if c is not None and event.phase == "start":
                hx, hy = self._handle_xy
                off = (hx - xy[0], hy - xy[1])
                c.grab_offset = off if all(math.isfinite(v) and abs(v) < 0.05 for v in off) else (0.0, 0.0)
            off = c.grab_offset if c is not None else (0.0, 0.0)
        if event.phase == "start":
            self.handle_drags += 1
        self._gizmo_event(cid, event.phase, np.array([xy[0] + off[0], xy[1] + off[1], 0.0]))

    def _gizmo_event(self, cid: int, phase: str, position: np.ndarray) -> None:
        try:
            xy: tuple[float, float] | None = hand_target(position)
        except InputError as err:
            xy = None
            self.refused += 1
            if self._on_reject is not None:
                self._on_reject(cid, str(err))
        release = False
        grab = False
        with self._lock:
            c = self._clients.get(cid)
            if c is None:
                return
            if phase == "start":
                c.dragging = True
                self._drop_holder(cid)
                self.holder = cid
                grab = True
            elif phase == "end":
                c.dragging = False
                c.last_pos = None  # snap back to the handle on the next frame
                if self.holder == cid:
                    self.holder = None
                    release = True
            held = self.holder == cid
        if grab:
            self.grabs += 1
            if self._on_event is not None:
                self._on_event("grab", cid)
        if held and xy is not None:
            self._post(xy)
        if release:
            self._release()

    def _drop_holder(self, new: int) -> None:
        """(Lock held.) The previous holder loses the hand: its gizmo snaps back to the handle
        even while its pointer is still down (its further moves are ignored)."""
        old = self._clients.get(self.holder) if self.holder is not None and self.holder != new else None
        if old is not None:
            old.dragging = False
            old.last_pos = None

    def take(self, client_id: int, at: tuple[float, float]) -> bool:
        """Browser ``client_id`` takes the hand without dragging: the hand holds the handle at
        ``at`` until this browser drags and releases it. False if the browser is unknown."""
        xy = hand_target(at)
        with self._lock:
            if client_id not in self._clients:
                return False
            self._drop_holder(client_id)
            self.holder = client_id
        self.grabs += 1
        self._post(xy)
        return True

    def _release(self) -> None:
        self.releases += 1
        self._post(None)
        if self._on_event is not None:
            self._on_event("release", None)

    def release_all(self) -> None:
        """Let go (e.g. the session was swapped)."""
        with self._lock:
            held = self.holder is not None
            self.holder = None
        if held:
            self._release()

    # -- per frame ----------------------------------------------------------------------------------
    def follow(self, handle_xy: tuple[float, float]) -> None:
        """Snap every gizmo nobody is dragging to the handle (cheap when nothing moved)."""
        with self._lock:
            self._handle_xy = (float(handle_xy[0]), float(handle_xy[1]))
            items = list(self._clients.values())
        for c in items:
            if c.dragging:
                continue
            last = c.last_pos
            if last is None or abs(last[0] - handle_xy[0]) > 2e-4 or abs(last[1] - handle_xy[1]) > 2e-4:
                c.last_pos = handle_xy
                try:
                    c.gizmo.position = (handle_xy[0], handle_xy[1], 0.01)
                except Exception:  # a client that just left
                    pass
