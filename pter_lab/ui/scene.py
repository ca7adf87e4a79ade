"""The 3-D scene of the browser lab: P-TER seen from above, to scale.

Static nodes (built once per device): grid, workspace outline, base. Per path: the target
path. Dynamic nodes, updated from a :class:`~pter_lab.ui.realtime.Snapshot` by
:meth:`SceneView.update` (the view loop, 30–60 Hz): the linkage (link 1, the short link 2
at θ2, the coupler parallel to link 1, the forearm parallel to link 2), the handle, the four
actuators at the base (disc colour = capacity / max, ring = stuck or slipping, label), the
hand target with its spring line to the handle, the hand-force arrow, desired and achieved
joint-torque arc arrows about the base, and a fading trace of the handle.

All nodes live in the z = 0 plane (small z offsets order the layers for the depth test).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from pter_lab.physics.device import ACTUATORS
from pter_lab.ui import draw

SHORT_NAMES = ("B1", "B2", "C=", "C×")
"""Labels of brake 1, brake 2, the direct clutch and the inverting clutch."""

LINK2_FRACTION = 1.0 / 3.0
"""Drawn length of the short link 2 as a fraction of l1 (illustrative: the device file has no such length)."""

FORCE_SCALE = 0.005
"""Length of the hand-force arrow per newton (m/N): 40 N → 0.2 m."""
TORQUE_SCALE = 8.0
"""Joint torque (N·m) drawn as an arc of 135°."""
TRACE_POINTS = 160
"""Handle positions kept in the fading trace (one per view frame that moved: ~3.5 s at 45 Hz)."""
PATH_SPACING = 0.006
"""Spacing of the drawn path's vertices (m); between 60 and 400 vertices."""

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

Z_GRID, Z_WS, Z_PATH, Z_TRACE, Z_LINK, Z_TOP = -0.004, -0.002, 0.0, 0.001, 0.003, 0.006


def _lift(seg: np.ndarray, z: float) -> np.ndarray:
    seg[:, :, 2] = z
    return seg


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
        self._build_fixed()
        self.set_device(device)

    # -- building ---------------------------------------------------------------------------------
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
        self.handle = sc.add_icosphere("/linkage/handle", radius=0.014, color=C_HANDLE, subdivisions=2,
                                       cast_shadow=False, receive_shadow=False)  # fmt: skip
        # actuators: a row of discs under the base
        self.act_discs = []
        self.act_rings = []
        self.act_labels = []
        ring = draw.circle_points((0.0, 0.0), 0.027, 16)
        for i, name in enumerate(ACTUATORS):
            x = -0.135 + 0.09 * i
            pos = (x, -0.10, 0.0)
            self.act_discs.append(
                sc.add_cylinder(
                    f"/actuators/{name}/disc",
                    radius=0.021,
                    height=0.004,
                    color=draw.activation_color(0),
                    cast_shadow=False,
                    receive_shadow=False,
                    position=(pos[0], pos[1], -0.002),
                )  # fmt: skip
            )
            self.act_rings.append(
                sc.add_line_segments(
                    f"/actuators/{name}/ring",
                    _lift(draw.segments_from_polyline(ring), 0.0),
                    C_IDLE,
                    thickness=0.006,
                    position=pos,
                )  # fmt: skip
            )
            self.act_labels.append(
                sc.add_label(
                    f"/actuators/{name}/label",
                    SHORT_NAMES[i],
                    position=(x, -0.132, 0.0),
                    anchor="top-center",
                    font_screen_scale=0.75,
                )  # fmt: skip
            )
        self._act_colors: list = [None] * 4
        self._ring_colors: list = [None] * 4
        # hand: target marker, spring, force arrow
        self.target = sc.add_line_segments("/hand/target", _lift(draw.segments_from_polyline(
            draw.circle_points((0.0, 0.0), 0.012, 12)), 0.0), C_FORCE, thickness=0.003, visible=False)  # fmt: skip
        self.spring = sc.add_line_segments("/hand/spring", np.zeros((1, 2, 3), np.float32), C_SPRING,
                                           thickness=0.003, visible=False)  # fmt: skip
        self.force = sc.add_arrows("/hand/force", np.zeros((1, 2, 3), np.float32), C_FORCE, shaft_radius=0.004,
                                   head_radius=0.010, head_length=0.02, visible=False)  # fmt: skip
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
        self.draft_line = None
        self.draft_points = None

    def set_device(self, device) -> None:
        """(Re)draw what depends on the device: the workspace outline."""
        if device is self.device:
            return
        self.device = device
        outlines = draw.workspace_outline(device, step=math.radians(3.0))
        segs = [draw.segments_from_polyline(o) for o in outlines]
        pts = _lift(np.concatenate(segs), Z_WS) if segs else np.zeros((1, 2, 3), np.float32)
        self.workspace_node = self.scene.add_line_segments("/workspace", pts, C_WORKSPACE, thickness=0.002)
        self.link2_length = LINK2_FRACTION * device.l1

    def set_path(self, path) -> None:
        """Draw the target path (None hides it)."""
        if path is None:
            if self.path_node is not None:
                self.path_node.visible = False
            return
        n = int(min(400, max(60, path.length / PATH_SPACING)))
        pts = path.sample(n)
        self.path_node = self.scene.add_line_segments("/path", _lift(draw.segments_from_polyline(pts), Z_PATH),
                                                      C_PATH, thickness=0.005)  # fmt: skip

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
            self.trace.push(hx, hy)
        self.trace_node.points = _lift(draw.segments_from_polyline(self.trace.ordered()), Z_TRACE)
        # hand
        tgt = frame.target
        if tgt is not None:
            self.target.position = (tgt[0], tgt[1], Z_TOP)
            self.spring.points = np.array([[[tgt[0], tgt[1], Z_TOP], [hx, hy, Z_TOP]]], np.float32)
        self.target.visible = tgt is not None
        self.spring.visible = tgt is not None
        fx, fy = frame.hand_force
        fmag = math.hypot(fx, fy)
        if fmag > 0.05:
            self.force.points = np.array([[[hx, hy, Z_TOP], [hx + FORCE_SCALE * fx, hy + FORCE_SCALE * fy, Z_TOP]]],
                                         np.float32)  # fmt: skip
        self.force.visible = fmag > 0.05
        # actuators
        info = frame.info
        if info is not None:
            self._label_tick += 1
            for i, spec in enumerate(dev.actuators):
                frac = info.capacity[i] / spec.max_torque if spec.max_torque > 0 else 0.0
                col = draw.activation_color(round(frac, 2))
                if col != self._act_colors[i]:
                    self._act_colors[i] = col
                    self.act_discs[i].color = col
                active = info.capacity[i] > spec.residual * 1.5 + 1e-6
                state = "stuck" if info.stuck[i] else "slip"
                ring = (C_STUCK if info.stuck[i] else C_SLIP) if active else C_IDLE
                if ring != self._ring_colors[i]:
                    self._ring_colors[i] = ring
                    self.act_rings[i].colors = np.array(ring, np.uint8)
                if self._label_tick % 4 == 0:
                    text = f"{SHORT_NAMES[i]} {info.capacity[i]:.1f}" + (f"\n{state}" if active else "\noff")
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

    def _torque_arcs(self, tau, th1: float, th2: float, dr: float) -> np.ndarray:
        a = draw.torque_arc(0.05 + dr, th1, float(tau[0]), TORQUE_SCALE)
        b = draw.torque_arc(0.075 + dr, th2, float(tau[1]), TORQUE_SCALE)
        return _lift(np.concatenate([a, b]), Z_TOP)
