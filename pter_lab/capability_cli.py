"""``pter-lab capability``: the workspace map of what the passive actuators can hold, as a figure.

For every handle position of a grid over the device's joint-limited workspace, the set of
forces the four actuators can put on the hand with all of them stuck at full capacity
(:func:`pter_lab.physics.capability.workspace_map`): its area (N²) and the largest force it
can hold in every direction (the inscribed radius about zero, N). The figure shows both maps
with the workspace boundary; the console prints their ranges.

    pter-lab capability --out map.png [--device FILE] [--grid 60]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pter_lab.config import plain_int
from pter_lab.errors import InputError
from pter_lab.output_files import Outputs
from pter_lab.plotting import pyplot

DEVICE_HELP = "device file, or `default` or `decoupled` (the bundled P-TER and its m12 = 0 twin; default: default)"
"""``--device``'s help, of ``capability`` and ``paths check``."""


def device_from_flag(spec: str, flag: str = "--device"):
    """The device a ``--device`` names: built in, or a file (a missing one named by the flag)."""
    from pter_lab.config import check_file
    from pter_lab.physics.device import BUILT_IN_DEVICES, Device

    if spec not in BUILT_IN_DEVICES:
        check_file(spec, "command line", flag)
    return Device.load(spec)


def add_parser(sub) -> None:
    c = sub.add_parser("capability", help="a figure: the achievable-force set across the workspace")
    c.add_argument("--out", required=True, metavar="OUT.png", help="the figure: .png, .pdf or .svg (needs matplotlib)")
    c.add_argument("--device", default="default", help=DEVICE_HELP)
    c.add_argument("--grid", type=plain_int, default=60, help="joint-angle grid per axis (2–400, default 60)")
    c.set_defaults(func=cmd_capability)


def cmd_capability(args: argparse.Namespace) -> int:
    from pter_lab.physics import capability
    from pter_lab.physics.device import BUILT_IN_DEVICES
    from pter_lab.report import check_plot_file

    if not 2 <= args.grid <= 400:
        raise InputError("command line", "--grid", str(args.grid), "an integer from 2 to 400")
    out = Path(args.out)
    check_plot_file(out, "--out")
    inputs = {} if args.device in BUILT_IN_DEVICES else {args.device: f"the device file {args.device}"}
    with Outputs(inputs) as written:
        written.reserve("--out", out)
        device = device_from_flag(args.device)
        xy, area, radius = capability.workspace_map(device, args.grid)
        if len(xy) == 0:
            raise InputError(args.device, "joint_limits_deg", "no pose inside the limits", "a non-empty workspace")
        written.write("--out", lambda f: write_figure(device, xy, area, radius, f))
        written.commit()
    print(f"pter-lab capability: {len(xy)} poses; force-set area {area.min():.0f}–{area.max():.0f} N², "
          f"force held in every direction {radius.min():.1f}–{radius.max():.1f} N (all stuck at full capacity); "
          f"figure {out}")  # fmt: skip
    return 0


def write_figure(device, xy, area, radius, out: Path) -> None:
    import numpy as np

    plt = pyplot()
    import matplotlib.tri as mtri

    from pter_lab.ui.draw import workspace_outline

    caps = ", ".join(f"{a.max_torque:g}" for a in device.actuators)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    try:
        tri = mtri.Triangulation(xy[:, 0], xy[:, 1])
        # drop the long triangles that bridge the workspace's concave parts
        p = xy[tri.triangles]
        longest = np.max(np.hypot(*(p - np.roll(p, 1, axis=1)).transpose(2, 0, 1)), axis=1)
        tri.set_mask(longest > 4.0 * np.median(longest))
    except (ValueError, RuntimeError):  # fewer than 3 poses, or all on a line (a coarse grid, a narrow device)
        tri = None
    for ax, values, label, cmap in ((axes[0], area, "area of the force set (N²)", "Purples"),
                                    (axes[1], radius, "force held in every direction (N)", "Greens")):  # fmt: skip
        if tri is not None:
            m = ax.tricontourf(tri, values, levels=14, cmap=cmap)
        else:  # the poses themselves, coloured
            m = ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap=cmap, s=40)
        for o in workspace_outline(device):
            ax.plot(o[:, 0], o[:, 1], color="0.4", lw=1)
        ax.plot([0], [0], "ko", ms=5)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.colorbar(m, ax=ax, label=label, shrink=0.85)
    axes[0].set_title("What the stuck actuators can hold at the handle")
    axes[1].set_title("Isotropic holding force")
    fig.suptitle(f"All four actuators stuck at full capacity ({caps} N·m): F = J⁻ᵀ·A·t, |t_i| ≤ c_max,i", fontsize=10)
    fig.savefig(out, dpi=110)
    plt.close(fig)
