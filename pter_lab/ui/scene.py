"""The 3-D scene of the browser lab: P-TER seen from above, to scale, labelled.

Static nodes (built once per device): grid, workspace boundary, base, the differential with
the two clutches. Per path: the target path, its start and an arrow giving its direction.
Dynamic nodes, updated from a :class:`~pter_lab.ui.realtime.Snapshot` by
:meth:`SceneView.update` (the view loop, 30–60 Hz): the linkage (link 1, the short link 2
at θ2, the coupler parallel to link 1, the forearm parallel to link 2), the handle, the two
brakes on their links at the base and the two clutches at the differential (disc colour =
capacity / max, ring = stuck, slipping or off, label with the capacity in N·m), the hand
target with its spring line to the handle, the hand-force arrow, desired and achieved
joint-torque arc arrows about the base, a fading trace of the handle, and around the handle
the achievable-force picture (:mod:`pter_lab.physics.capability`):

- the set of forces the actuators can put on the hand at full capacity for the current slip
  signs (a stuck actuator any torque in [−c_max, c_max], a slipping one only against its
  slip), mapped to the handle by F = J⁻ᵀτ: what the law can ask for next;
- the set for the capacities in effect now (a slipping actuator gives exactly −c·sign(s));
- the force the law wants, J⁻ᵀτ_desired, and the force it got, J⁻ᵀA·t.

A toggle shows the workspace map: the area of the all-stuck force set at c_max across the
workspace (how strongly the device can hold the hand, by place).

All nodes live in the z = 0 plane (small z offsets order the layers for the depth test).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from pter_lab.physics import capability
from pter_lab.physics.device import ACTUATORS
from pter_lab.ui import draw

SHORT_NAMES = ("B1", "B2", "C=", "C×")
"""Labels of brake 1, brake 2, the direct clutch and the inverting clutch."""
LONG_NAMES = ("brake 1 (link 1)", "brake 2 (link 2)", "clutch = (θ1−θ2)", "clutch × (θ1+θ2)")

LINK2_FRACTION = 1.0 / 3.0
"""Drawn length of the short link 2 as a fraction of l1 (illustrative: the device file has no such length)."""

FORCE_SCALE = 0.002
"""Length of every force drawn at the handle per newton (m/N): 50 N → 0.1 m."""
TORQUE_SCALE = 8.0
"""Joint torque (N·m) drawn as an arc of 135°."""
TRACE_POINTS = 160
"""Handle positions kept in the fading trace (one per view frame that moved: ~3.5 s at 45 Hz)."""
PATH_SPACING = 0.006
"""Spacing of the drawn path's vertices (m); between 60 and 400 vertices."""
BRAKE_AT = (0.15, 1.0)
"""Where the brake discs ride: metres from the base along link 1; the fraction of the drawn
link 2 (1: at its end, where the coupler is pinned)."""
CLUTCH_AT = ((-0.055, -0.075), (0.055, -0.075))
"""Where the two clutches are drawn: at the differential, below the base (m)."""
DISC_RADIUS = 0.017
MAP_GRID = 48
"""Joint-angle grid of the workspace map (MAP_GRID² samples, those inside the limits kept)."""
MAX_SET_VERTICES = 8
"""A zonogon of four actuators has at most 8 vertices."""
OFF_FACTOR = 1.5
"""An actuator is *off* when its capacity is at most this times its residual drag (+1 µN·m)."""

# colours
C_LINK1 = (40, 70, 160)
C_LINK2 = (30, 140, 90)
C_BASE = (60, 60, 60)
C_HANDLE = (20, 20, 20)
C_PATH = (40, 110, 230)
C_TRACE_NEW = (205, 30, 140)
C_TRACE_OLD = (250, 235, 245)
C_SPRING = (150, 150, 150)
C_FORCE = (220, 90, 0)
C_WORKSPACE = (150, 150, 150)
C_DRAFT = (240, 140, 0)
C_TORQUE = ((40, 70, 160), (30, 140, 90))
C_TORQUE_DESIRED = ((150, 170, 235), (140, 215, 175))
C_STUCK = (20, 40, 180)
C_SLIP = (240, 120, 0)
C_IDLE = (200, 200, 200)
C_SET = (120, 40, 170)
C_SET_NOW = (200, 150, 230)
C_WANT = (0, 170, 200)
C_GOT = (120, 40, 170)
C_LABEL_DIM = (90, 90, 90)

Z_MAP, Z_GRID, Z_WS, Z_PATH, Z_TRACE, Z_LINK, Z_TOP = -0.006, -0.004, -0.002, 0.0, 0.001, 0.003, 0.006


def _lift(seg: np.ndarray, z: float) -> np.ndarray:
    seg[:, :, 2] = z
    return seg


def actuator_state(capacity: float, residual: float, stuck: bool) -> str:
    """"off", "stuck" or "slipping": the one word the scene and the panel show for an actuator.

    An actuator whose capacity is no more than its residual drag (times :data:`OFF_FACTOR`) is
    off whatever its slip: it holds nothing.
    """
    if not capacity > OFF_FACTOR * residual + 1e-6:
        return "off"
    return "stuck" if stuck else "slipping"


def torque_words(out, info, device) -> str:
    """The status line comparing the law's joint torque with what the physics gave, in words
    (see :func:`pter_lab.physics.capability.explain`); "" for a law without a desired torque."""
    if out is None or out.tau_desired is None or info is None:
        return ""
    t, m = info.torque, out.motor_torque
    got = (t[0] + t[2] + t[3] + m[0], t[1] - t[2] + t[3] + m[1])
    if any(m):  # the active twin has motors: anything is reachable
        return (f"τ desired ({out.tau_desired[0]:+.2f}, {out.tau_desired[1]:+.2f}) · got ({got[0]:+.2f}, "
                f"{got[1]:+.2f}) N·m (motors)")  # fmt: skip
    c_max = [a.max_torque for a in device.actuators]
    _, why = capability.explain(out.tau_desired, got, info.velocity, out.capacities, info.capacity, info.slip, c_max)
    return (f"τ desired ({out.tau_desired[0]:+.2f}, {out.tau_desired[1]:+.2f}) · got A·t ({got[0]:+.2f}, "
            f"{got[1]:+.2f}) N·m — {why}")  # fmt: skip


def _polygon_segments(v: np.ndarray, center: tuple[float, float], scale: float, n: int, z: float) -> np.ndarray:
    """A closed polygon (V, 2) of forces drawn about ``center``: ``n`` segments (padded with
    degenerate ones), so the node keeps one shape."""
    seg = np.zeros((n, 2, 3), np.float32)
    p = np.asarray(center) + scale * np.asarray(v, dtype=np.float64)
    k = len(p)
    for i in range(n):
        a, b = (p[i], p[(i + 1) % k]) if i < k else (p[k - 1], p[k - 1])
        seg[i, 0, :2] = a
        seg[i, 1, :2] = b
    seg[:, :, 2] = z
    return seg


def map_colors(values: np.ndarray) -> np.ndarray:
    """Colours (K, 3) uint8 of a workspace map: pale (smallest) to deep violet (largest)."""
    v = np.asarray(values, dtype=np.float64)
    lo, hi = float(v.min()), float(v.max())
    t = (v - lo) / (hi - lo) if hi > lo else np.zeros_like(v)
    a, b = np.array([245, 238, 250], float), np.array([120, 60, 190], float)
    return np.round(a * (1 - t[:, None]) + b * t[:, None]).astype(np.uint8)


class SceneView:
    """Builds and updates the shared scene (``server.scene``: every browser sees it).

    Args:
        server: the viser server.
        device: the device drawn (call :meth:`set_device` when the session's device changes).
    """

    def __init__(self, server: viser.ViserServer, device) -> None:
        self.server = server
        self.scene = server.scene
        self.device = None
        self.trace = draw.Ring(TRACE_POINTS)
        self._generation = -1
        self._label_tick = 0
        self._last_labels: list[str] = [""] * 4
        self.show_labels = True
        self.show_forces = True
        self.show_map = False
        self.drawn_set: np.ndarray | None = None
        """The achievable-force set (N, vertices (V, 2)) last drawn at the handle (for tests)."""
        self.drawn_set_now: np.ndarray | None = None
        self.drawn_from: tuple | None = None
        """The (θ, slip, capacity) of the frame the sets were drawn for."""
        self.map_node = None
        self.map_values: tuple[float, float] | None = None
        self._build_fixed()
        self.set_device(device)

    # -- building ---------------------------------------------------------------------------------
    def _label(self, name: str, text: str, pos, anchor="center-center", scale: float = 0.7):
        return self.scene.add_label(name, text, position=(pos[0], pos[1], Z_TOP), anchor=anchor,
                                    font_screen_scale=scale)  # fmt: skip

    def _build_fixed(self) -> None:
        sc = self.scene
        sc.configure_environment_map(None)  # HDRI lighting freezes software-rendered pages
        sc.configure_default_lights(True, cast_shadow=False)
        self.grid = sc.add_grid("/grid", width=1.3, height=0.9, plane="xy", cell_size=0.05, section_size=0.1,
                    cell_color=(228, 228, 228), section_color=(200, 200, 200), shadow_opacity=0.0,
                    position=(0.0, 0.2, Z_GRID))  # fmt: skip
        sc.add_cylinder("/base", radius=0.03, height=0.004, color=C_BASE, cast_shadow=False, receive_shadow=False,
                        position=(0.0, 0.0, -0.003))  # fmt: skip
        bar_colors = np.array([[C_LINK1] * 2, [C_LINK2] * 2, [C_LINK1] * 2, [C_LINK2] * 2], np.uint8)
        self.links = sc.add_line_segments("/linkage/bars", np.zeros((4, 2, 3), np.float32), bar_colors,
                                          thickness=0.012)  # fmt: skip
        self.joints = sc.add_point_cloud("/linkage/joints", np.zeros((4, 3), np.float32), (250, 250, 250),
                                         point_size=0.008, point_shape="circle", precision="float32")  # fmt: skip
        self.handle = sc.add_icosphere("/linkage/handle", radius=0.016, color=C_HANDLE, subdivisions=2,
                                       cast_shadow=False, receive_shadow=False)  # fmt: skip
        # the differential: a box below the base joined to it, carrying the two clutches
        (ax, ay), (bx, by) = CLUTCH_AT
        box = np.array([[ax - 0.03, ay - 0.028], [bx + 0.03, ay - 0.028], [bx + 0.03, by + 0.028],
                        [ax - 0.03, ay + 0.028], [ax - 0.03, ay - 0.028]])  # fmt: skip
        diff = np.concatenate([draw.segments_from_polyline(box),
                               draw.segments_from_polyline(np.array([[0.0, -0.03], [0.0, ay + 0.028]]))])  # fmt: skip
        sc.add_line_segments("/differential/box", _lift(diff, Z_WS), C_BASE, thickness=0.002)
        # actuators: brakes on their links at the base (moved each frame), clutches at the differential
        self.act_discs = []
        self.act_rings = []
        self.act_labels = []
        ring = draw.circle_points((0.0, 0.0), DISC_RADIUS + 0.004, 20)
        for i, name in enumerate(ACTUATORS):
            pos = (0.0, 0.0) if i < 2 else CLUTCH_AT[i - 2]
            self.act_discs.append(sc.add_cylinder(
                f"/actuators/{name}/disc", radius=DISC_RADIUS, height=0.004, color=draw.activation_color(0),
                cast_shadow=False, receive_shadow=False, position=(pos[0], pos[1], Z_LINK + 0.002),
                wxyz=(1.0, 0.0, 0.0, 0.0)))  # fmt: skip
            self.act_rings.append(sc.add_line_segments(
                f"/actuators/{name}/ring", _lift(draw.segments_from_polyline(ring), 0.0), C_IDLE, thickness=0.006,
                position=(pos[0], pos[1], Z_LINK + 0.004)))  # fmt: skip
            self.act_labels.append(sc.add_label(
                f"/actuators/{name}/label", SHORT_NAMES[i] + "\noff", position=(pos[0], pos[1] - 0.024, Z_TOP),
                anchor="top-center", font_screen_scale=0.8))  # fmt: skip
        self._act_colors: list = [None] * 4
        self._ring_colors: list = [None] * 4
        # names of the parts
        self.name_labels = {
            "base": self._label("/names/base", "base", (-0.034, -0.012), "center-right"),
            "differential": self._label("/names/differential", "differential", (ax - 0.035, ay), "center-right", 0.6),
            "link 1": self._label("/names/link1", "link 1", (0, 0), "bottom-center"),
            "link 2": self._label("/names/link2", "link 2", (0, 0), "bottom-center", 0.6),
            "forearm": self._label("/names/forearm", "forearm", (0, 0), "bottom-center"),
            "handle": self._label("/names/handle", "handle (drag me)", (0, 0), "top-left"),
            "hand target": self._label("/names/target", "hand target", (0, 0), "bottom-left", 0.6),
        }
        self.name_labels["hand target"].visible = False
        # hand: target marker, spring, force arrow
        self.target = sc.add_line_segments("/hand/target", _lift(draw.segments_from_polyline(
            draw.circle_points((0.0, 0.0), 0.012, 12)), 0.0), C_FORCE, thickness=0.003, visible=False)  # fmt: skip
        self.spring = sc.add_line_segments("/hand/spring", np.zeros((1, 2, 3), np.float32), C_SPRING,
                                           thickness=0.003, visible=False)  # fmt: skip
        self.force = sc.add_arrows("/hand/force", np.zeros((1, 2, 3), np.float32), C_FORCE, shaft_radius=0.003,
                                   head_radius=0.008, head_length=0.016, visible=False)  # fmt: skip
        # the achievable-force picture
        n = MAX_SET_VERTICES
        self.set_node = sc.add_line_segments("/forces/available", np.zeros((n, 2, 3), np.float32), C_SET,
                                             thickness=0.004)  # fmt: skip
        self.set_now_node = sc.add_line_segments("/forces/now", np.zeros((n, 2, 3), np.float32), C_SET_NOW,
                                                 thickness=0.003)  # fmt: skip
        self.want_node = sc.add_arrows("/forces/wanted", np.zeros((1, 2, 3), np.float32), C_WANT, shaft_radius=0.0025,
                                       head_radius=0.007, head_length=0.014, visible=False)  # fmt: skip
        self.got_node = sc.add_arrows("/forces/got", np.zeros((1, 2, 3), np.float32), C_GOT, shaft_radius=0.0035,
                                      head_radius=0.008, head_length=0.016, visible=False)  # fmt: skip
        self.set_label = self._label("/forces/label", "achievable forces", (0, 0), "bottom-left", 0.6)
        # torque arcs: joint 1 inside, joint 2 outside; desired thin and light, achieved thick
        n = 26
        col_a = np.concatenate([np.full((n, 2, 3), C_TORQUE[0]), np.full((n, 2, 3), C_TORQUE[1])]).astype(np.uint8)
        col_d = np.concatenate([np.full((n, 2, 3), C_TORQUE_DESIRED[0]),
                                np.full((n, 2, 3), C_TORQUE_DESIRED[1])]).astype(np.uint8)  # fmt: skip
        self.tau_achieved = sc.add_line_segments("/torque/achieved", np.zeros((2 * n, 2, 3), np.float32), col_a,
                                                 thickness=0.006)  # fmt: skip
        self.tau_desired = sc.add_line_segments("/torque/desired", np.zeros((2 * n, 2, 3), np.float32), col_d,
                                                thickness=0.003, visible=False)  # fmt: skip
        # trace
        self.trace_node = sc.add_line_segments(
            "/trace", np.zeros((TRACE_POINTS - 1, 2, 3), np.float32),
            draw.fading_colors(TRACE_POINTS - 1, C_TRACE_NEW, C_TRACE_OLD), thickness=0.004,
        )  # fmt: skip
        self.path_node = None
        self.path_start = None
        self.path_arrow = None
        self.path_label = None
        self.draft_line = None
        self.draft_points = None

    def bounds(self) -> tuple[float, float, float, float]:
        """The box (x0, y0, x1, y1) (m) the camera fits: the workspace, the base and the differential."""
        pts = np.concatenate(self._outlines) if self._outlines else np.zeros((1, 2))
        (ax, ay), (bx, _) = CLUTCH_AT
        x0, y0 = min(float(pts[:, 0].min()), ax - 0.05), min(float(pts[:, 1].min()), ay - 0.06)
        x1, y1 = max(float(pts[:, 0].max()), bx + 0.05), float(pts[:, 1].max()) + 0.02
        return x0, y0, x1, y1

    def set_device(self, device) -> None:
        """(Re)draw what depends on the device: the workspace boundary (and the map, if shown)."""
        if device is self.device:
            return
        self.device = device
        self._outlines = draw.workspace_outline(device, step=math.radians(3.0))
        segs = [draw.segments_from_polyline(o) for o in self._outlines]
        pts = _lift(np.concatenate(segs), Z_WS) if segs else np.zeros((1, 2, 3), np.float32)
        self.workspace_node = self.scene.add_line_segments("/workspace", pts, C_WORKSPACE, thickness=0.002)
        if self._outlines:
            o = self._outlines[0]
            top = o[int(np.argmax(o[:, 1] - 0.3 * np.abs(o[:, 0])))]
            self.ws_label = self._label("/names/workspace", "workspace boundary", (top[0], top[1] + 0.006),
                                        "bottom-center", 0.6)  # fmt: skip
            self.ws_label.visible = self.show_labels
        self.link2_length = LINK2_FRACTION * device.l1
        self.map_node = None
        self.map_values = None
        if self.show_map:
            self._draw_map()

    def set_path(self, path) -> None:
        """Draw the target path with its start and direction (None hides it)."""
        nodes = (self.path_node, self.path_start, self.path_arrow, self.path_label)
        if path is None:
            for node in nodes:
                if node is not None:
                    node.visible = False
            return
        n = int(min(400, max(60, path.length / PATH_SPACING)))
        pts = path.sample(n)
        self.path_node = self.scene.add_line_segments("/path", _lift(draw.segments_from_polyline(pts), Z_PATH),
                                                      C_PATH, thickness=0.005)  # fmt: skip
        p0 = np.asarray(pts[0], dtype=np.float64)
        tx, ty = path.tangent_at(0.0)
        norm = math.hypot(tx, ty) or 1.0
        d = np.array([tx, ty]) / norm
        self.path_start = self.scene.add_icosphere("/path_start", radius=0.008, color=C_PATH, subdivisions=1,
                                                   cast_shadow=False, receive_shadow=False,
                                                   position=(p0[0], p0[1], Z_PATH))  # fmt: skip
        tip = p0 + 0.05 * d
        self.path_arrow = self.scene.add_arrows("/path_direction", np.array([[[p0[0], p0[1], Z_TOP],
                                                [tip[0], tip[1], Z_TOP]]], np.float32), C_PATH, shaft_radius=0.003,
                                                head_radius=0.008, head_length=0.016)  # fmt: skip
        side = np.array([-d[1], d[0]])  # to the left of the direction of travel
        at = p0 + 0.015 * side
        self.path_label = self._label("/names/path", "path start", at, "center-right" if side[0] < 0 else
                                      "center-left", 0.6)  # fmt: skip
        self.path_label.visible = self.show_labels

    def set_draft(self, points: list[tuple[float, float]], curve: np.ndarray | None) -> None:
        """Show the path being drawn: clicked points and the spline through them."""
        sc = self.scene
        if not points:
            for node in (self.draft_line, self.draft_points):
                if node is not None:
                    node.visible = False
            return
        p3 = np.zeros((len(points), 3), np.float32)
        p3[:, :2] = points
        p3[:, 2] = Z_TOP
        self.draft_points = sc.add_point_cloud("/draft/points", p3, C_DRAFT, point_size=0.014, point_shape="circle",
                                               precision="float32")  # fmt: skip
        if curve is not None and len(curve) >= 2:
            self.draft_line = sc.add_line_segments("/draft/curve", _lift(draw.segments_from_polyline(curve), Z_TOP),
                                                   C_DRAFT, thickness=0.003)  # fmt: skip
        elif self.draft_line is not None:
            self.draft_line.visible = False

    # -- options ------------------------------------------------------------------------------------
    def set_labels(self, on: bool) -> None:
        self.show_labels = bool(on)
        for node in [*self.name_labels.values(), getattr(self, "ws_label", None), self.path_label, self.set_label]:
            if node is not None:
                node.visible = self.show_labels
        self.name_labels["hand target"].visible = False  # shown again with the target

    def set_forces(self, on: bool) -> None:
        self.show_forces = bool(on)
        for node in (self.set_node, self.set_now_node, self.want_node, self.got_node, self.set_label):
            node.visible = self.show_forces

    def set_map(self, on: bool) -> None:
        self.show_map = bool(on)
        if self.show_map and self.map_node is None:
            self._draw_map()
        if self.map_node is not None:
            self.map_node.visible = self.show_map

    def _draw_map(self) -> None:
        xy, area, _radius = capability.workspace_map(self.device, MAP_GRID)
        if len(xy) == 0:
            return
        p = np.zeros((len(xy), 3), np.float32)
        p[:, :2] = xy
        p[:, 2] = Z_MAP
        self.map_values = (float(area.min()), float(area.max()))
        self.map_node = self.scene.add_point_cloud("/workspace_map", p, map_colors(area), point_size=0.022,
                                                   point_shape="circle", precision="float32")  # fmt: skip

    def add_gui(self, gui) -> None:
        """The *Scene* folder: what to show, and the legend of the colours."""
        with gui.add_folder("Scene", expand_by_default=False):
            cb_labels = gui.add_checkbox("Labels", self.show_labels)
            cb_forces = gui.add_checkbox("Achievable forces", self.show_forces,
                                         hint="forces the actuators can put on the hand")  # fmt: skip
            cb_map = gui.add_checkbox("Workspace map", self.show_map,
                                      hint="area of the all-stuck force set at full capacity, by place")  # fmt: skip
            self.legend = gui.add_markdown(self.legend_text())

        @cb_labels.on_update
        def _(event) -> None:
            self.set_labels(bool(cb_labels.value))

        @cb_forces.on_update
        def _(event) -> None:
            self.set_forces(bool(cb_forces.value))

        @cb_map.on_update
        def _(event) -> None:
            self.set_map(bool(cb_map.value))
            self.legend.content = self.legend_text()

        self.cb_labels, self.cb_forces, self.cb_map = cb_labels, cb_forces, cb_map

    def legend_text(self) -> str:
        def sw(rgb, ch="■") -> str:
            return f'<span style="color:rgb{tuple(rgb)}">{ch}</span>'

        ramp = "".join(sw(draw.activation_color(f)) for f in (0.0, 0.25, 0.5, 0.75, 1.0))
        lines = [
            f"**Actuators** — disc: capacity / max {ramp} 0 → 1; ring: {sw(C_STUCK, '◯')} stuck · "
            f"{sw(C_SLIP, '◯')} slipping · {sw(C_IDLE, '◯')} off (capacity ≤ residual drag)",
            f"**Forces at the handle** ({1 / FORCE_SCALE / 100:.0f} N per cm): {sw(C_SET, '⬡')} achievable at full "
            f"capacity for the current slips · {sw(C_SET_NOW, '⬡')} with the capacities now · {sw(C_WANT, '➜')} "
            f"the law wants (J⁻ᵀτ desired) · {sw(C_GOT, '➜')} it got (J⁻ᵀA·t) · {sw(C_FORCE, '➜')} the hand's force",
            f"**Joint torques** about the base: arcs, {TORQUE_SCALE:g} N·m per 135° (light: desired)",
        ]
        if self.show_map and self.map_values is not None:
            lo, hi = self.map_values
            lines.append(f"**Map**: area of the all-stuck force set at full capacity, {sw((245, 238, 250))} "
                         f"{lo:.0f} → {sw((120, 60, 190))} {hi:.0f} N² (larger: holds harder)")  # fmt: skip
        return "  \n".join(lines)

    # -- per frame ----------------------------------------------------------------------------------
    def update(self, snap) -> None:
        """Bring the dynamic nodes to ``snap`` (call inside ``server.atomic()``)."""
        session = snap.session
        dev = session.device
        if dev is not self.device:
            self.set_device(dev)
        if snap.generation != self._generation:
            self._generation = snap.generation
            self.trace.clear()
        frame = snap.frame
        th1, th2 = frame.state.theta
        pts = draw.linkage(dev.l1, dev.l2, th1, th2, self.link2_length)
        self.links.points = _lift(draw.linkage_segments(pts), Z_LINK)
        j = np.zeros((4, 3), np.float32)
        for i, k in enumerate(("base", "elbow", "link2_end", "coupler_end")):
            j[i, :2] = pts[k]
        j[:, 2] = Z_LINK + 0.001
        self.joints.points = j
        hx, hy = (float(v) for v in pts["handle"])
        self.handle.position = (hx, hy, Z_LINK)
        if not self.trace or np.hypot(*(self.trace.ordered()[-1] - (hx, hy))) > 1e-5:
            self.trace.push(hx, hy)  # the trace is resent only when it gained a point (~5 KB a time)
            self.trace_node.points = _lift(draw.segments_from_polyline(self.trace.ordered()), Z_TRACE)
        self._label_tick += 1
        relabel = True  # labels move with the parts (viser sends a property only when it changed)
        # the brakes ride on their links at the base
        u1, u2 = np.array([math.cos(th1), math.sin(th1)]), np.array([math.cos(th2), math.sin(th2)])
        for i, (u, r, turn) in enumerate(((u1, BRAKE_AT[0], -1.0), (u2, BRAKE_AT[1] * self.link2_length, 1.0))):
            x, y = float(r * u[0]), float(r * u[1])
            self.act_discs[i].position = (x, y, Z_LINK + 0.002)
            self.act_rings[i].position = (x, y, Z_LINK + 0.004)
            if relabel:  # beside the disc, on the side away from the other link
                nx, ny = -turn * u[1], turn * u[0]
                self.act_labels[i].position = (x + 0.045 * nx, y + 0.045 * ny, Z_TOP)
        if relabel and self.show_labels:
            self._move_name_labels(pts, frame.target)
        # hand
        tgt = frame.target
        if tgt is not None:
            self.target.position = (tgt[0], tgt[1], Z_TOP)
            self.spring.points = np.array([[[tgt[0], tgt[1], Z_TOP], [hx, hy, Z_TOP]]], np.float32)
        self.target.visible = tgt is not None
        self.spring.visible = tgt is not None
        self.name_labels["hand target"].visible = tgt is not None and self.show_labels
        fx, fy = frame.hand_force
        fmag = math.hypot(fx, fy)
        if fmag > 0.05:
            self.force.points = np.array([[[hx, hy, Z_TOP], [hx + FORCE_SCALE * fx, hy + FORCE_SCALE * fy, Z_TOP]]],
                                         np.float32)  # fmt: skip
        self.force.visible = fmag > 0.05
        # actuators
        info = frame.info
        if info is not None:
            for i, spec in enumerate(dev.actuators):
                frac = info.capacity[i] / spec.max_torque if spec.max_torque > 0 else 0.0
                col = draw.activation_color(round(frac, 2))
                if col != self._act_colors[i]:
                    self._act_colors[i] = col
                    self.act_discs[i].color = col
                state = actuator_state(info.capacity[i], spec.residual, info.stuck[i])
                ring = {"stuck": C_STUCK, "slipping": C_SLIP, "off": C_IDLE}[state]
                if ring != self._ring_colors[i]:
                    self._ring_colors[i] = ring
                    self.act_rings[i].colors = np.array(ring, np.uint8)
                if relabel:
                    text = f"{SHORT_NAMES[i]} {info.capacity[i]:.1f} N·m\n{state}"
                    if text != self._last_labels[i]:
                        self._last_labels[i] = text
                        self.act_labels[i].text = text
            # torques: achieved = A·t (+ motor torque of the active twin)
            t = info.torque
            out = frame.out
            motor = out.motor_torque if out is not None else (0.0, 0.0)
            ach = (t[0] + t[2] + t[3] + motor[0], t[1] - t[2] + t[3] + motor[1])
            self.tau_achieved.points = self._torque_arcs(ach, th1, th2, 0.0)
            des = out.tau_desired if out is not None else None
            if des is not None:
                self.tau_desired.points = self._torque_arcs(des, th1, th2, 0.008)
            self.tau_desired.visible = des is not None
            if self.show_forces:
                self._draw_forces(dev, (th1, th2), (hx, hy), info, ach, des)
        elif self.show_forces:  # no step to show (a replay of a trace): no set to draw
            for node in (self.set_node, self.set_now_node, self.want_node, self.got_node, self.set_label):
                node.visible = False

    def _move_name_labels(self, pts: dict, target) -> None:
        nl = self.name_labels
        e, p, q, h = pts["elbow"], pts["link2_end"], pts["coupler_end"], pts["handle"]
        nl["link 1"].position = (0.62 * e[0], 0.62 * e[1], Z_TOP)
        u2 = np.asarray(p) / (np.hypot(*p) or 1.0)
        nl["link 2"].position = (0.45 * p[0] - 0.03 * u2[1], 0.45 * p[1] + 0.03 * u2[0], Z_TOP)
        mid = 0.5 * (np.asarray(q) + np.asarray(h))
        nl["forearm"].position = (float(mid[0]), float(mid[1]), Z_TOP)
        nl["handle"].position = (float(h[0]) + 0.02, float(h[1]) - 0.012, Z_TOP)
        if target is not None:
            nl["hand target"].position = (target[0] + 0.014, target[1] + 0.01, Z_TOP)

    def _draw_forces(self, dev, theta, at, info, tau_got, tau_desired) -> None:
        c_max = [a.max_torque for a in dev.actuators]
        try:
            J = dev.jacobian(*theta)
            avail = capability.force_set(dev, theta, *capability.intervals_available(c_max, info.slip))
            now = capability.force_set(dev, theta, *capability.intervals_now(info.capacity, info.slip))
            got = capability.to_handle(J, np.asarray(tau_got))
            want = None if tau_desired is None else capability.to_handle(J, np.asarray(tau_desired))
        except ValueError:  # a singular pose: no finite force
            for node in (self.set_node, self.set_now_node, self.want_node, self.got_node):
                node.visible = False
            return
        self.drawn_set, self.drawn_set_now = avail, now
        self.drawn_from = (tuple(theta), tuple(info.slip), tuple(info.capacity))
        n = MAX_SET_VERTICES
        self.set_node.points = _polygon_segments(avail, at, FORCE_SCALE, n, Z_TOP)
        self.set_now_node.points = _polygon_segments(now, at, FORCE_SCALE, n, Z_TOP + 0.0005)
        self.set_node.visible = self.set_now_node.visible = True
        self.set_label.visible = self.show_labels
        for node, f in ((self.got_node, got), (self.want_node, want)):
            show = f is not None and math.hypot(*f) > 0.2
            if show:
                node.points = np.array([[[at[0], at[1], Z_TOP], [at[0] + FORCE_SCALE * f[0],
                                         at[1] + FORCE_SCALE * f[1], Z_TOP]]], np.float32)  # fmt: skip
            node.visible = show
        if self.show_labels:
            top = int(np.argmax(avail[:, 1])) if len(avail) else 0
            p = np.asarray(at) + FORCE_SCALE * avail[top]
            self.set_label.position = (float(p[0]) + 0.006, float(p[1]) + 0.004, Z_TOP)

    def _torque_arcs(self, tau, th1: float, th2: float, dr: float) -> np.ndarray:
        a = draw.torque_arc(0.05 + dr, th1, float(tau[0]), TORQUE_SCALE)
        b = draw.torque_arc(0.075 + dr, th2, float(tau[1]), TORQUE_SCALE)
        return _lift(np.concatenate([a, b]), Z_TOP)
