"""The README's results-table claims over sensor seeds (figures, not a test).

README §9's table (``tools/results.py``) runs each guided drag once, on its file's own
sensor seed (1–7). This re-runs the same runs (the laws and translators of ``RUNS`` in
tools/results.py, built as ``pter_lab.compare.compare`` builds them: realistic sensors,
the Kalman estimator, the file's law parameters) with the file's seed replaced by each of
seeds 0 … N−1, and prints:

1. RMS path error (mm) of every drag × law/translator, one column per seed;
2. a check of the table itself: where a seed equals a file's own, the run must give the
   row of results/results.json (path error, progress, work, torque tracking);
3. for each claim of the README's "Reading it" list, the figure it quotes (its range over
   the drags × seeds, and per seed), on how many seeds it holds, and where it fails.

A quoted range ("3.4–12.6 mm") holds on a seed when every drag's figure on that seed lies
inside it at the README's rounding (3.35 ≤ x < 12.65). "At or below the twin": predictive
RMS ≤ the active twin's on the same drag and seed. "Drifts": RMS at least 1.25× that of
impedance + ``cone`` on the same drag and seed; "stalls" / "stuck": progress below half of
impedance + ``cone``'s.

Run progress goes to stderr, the tables and claims to stdout.

    .venv/bin/python benchmarks/bench_seeds.py                 # seeds 0–4, 350 runs (~10 min on 2 free cores)
    .venv/bin/python benchmarks/bench_seeds.py --quick         # seeds 0–1, 140 runs (~4 min)
    .venv/bin/python benchmarks/bench_seeds.py --seeds 8 --drags square,s_curve --jobs 1
    .venv/bin/python benchmarks/bench_seeds.py --json runs.json     # also keep every run's figures
    .venv/bin/python benchmarks/bench_seeds.py --from runs.json     # the summary again, running nothing

Run time is ~230 s of CPU per seed for the 7 drags (58,000 steps under each of the 10
laws/translators), half of it the predictive law (~1.8 ms per step against 0.1–0.35 ms
for the others); with 2 processes the wall time is about half that, if both cores are free.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pter_lab.control import law_class  # noqa: E402
from pter_lab.scenario import Scenario  # noqa: E402
from pter_lab.session import Session  # noqa: E402
from tools.results import RUNS  # noqa: E402

FILES = sorted(ROOT.glob("scenarios/guided_*.yaml"))
DRAGS = [p.stem.removeprefix("guided_") for p in FILES]
TABLE = ROOT / "results" / "results.json"
COST = {"predictive": 1.8, "free": 0.1}  # ms per step, roughly: the slow runs go first
CLOSES = ("base_arc", "radial_line", "offset_circle", "s_curve", "straight_line")  # README: at or below the twin
DRIFT, STALL = 1.25, 0.5


def plan() -> list[tuple[str, str | None]]:
    """(law, translator) of every run on a drag, as ``compare`` makes them from RUNS."""
    out = []
    for law, trs in RUNS:
        uses = law_class(law).uses_translator
        out.extend((law, tr) for tr in ((trs or ["cone"]) if uses else [None]))
    return out


def label(law: str, tr: str | None) -> str:
    return f"{law}+{tr}" if tr else law


def run(job: tuple[str, int, str, str | None]) -> dict:
    """One drag on one seed under one law: the figures the claims use."""
    drag, seed, law, tr = job
    sc = Scenario.from_yaml(ROOT / "scenarios" / f"guided_{drag}.yaml")
    own = sc.seed
    sc = dataclasses.replace(sc, seed=seed)
    s = Session.from_scenario(sc, law=law, translator=tr)
    t0 = time.perf_counter()
    s.run(sc.steps)
    wall = time.perf_counter() - t0
    m = s.metrics(scenario=sc.name, wall_time=0.0)
    e, tt = m["energy_J"], m["torque_tracking"]
    return {
        "drag": drag, "seed": seed, "own_seed": own, "law": law, "translator": m["translator"], "label": label(law, tr),
        "rms": m["path_error_m"]["rms"], "max": m["path_error_m"]["max"], "progress": m["progress_m"],
        "human": e["human_work"], "motor": e["motor_work"], "dissipated": sum(e["dissipated"].values()) + e["stopping"],
        "tau_rms": tt["rms_error_Nm"] if tt else None, "exact": tt["exact_fraction"] if tt else None,
        "violations": m["passivity"]["violations"], "wall_s": wall,
    }  # fmt: skip


# -- the summary ----------------------------------------------------------------------------


class Runs:
    """The rows by (drag, seed, label)."""

    def __init__(self, rows: list[dict], drags: list[str], seeds: list[int]):
        self.by = {}
        for r in rows:
            self.by[(r["drag"], r["seed"], r["label"])] = dict(r)
        self.drags, self.seeds = drags, seeds

    def get(self, drag: str, seed: int, lab: str, key: str) -> float:
        return self.by[(drag, seed, lab)][key]

    def have(self, *drags: str) -> list[str]:
        return [d for d in drags if d in self.drags]


def rng(vals: list[float], spec: str = ".2f") -> str:
    return f"{min(vals):{spec}}–{max(vals):{spec}}" if vals else "—"


def bounds(lo: str, hi: str) -> tuple[float, float]:
    """The interval a quoted range stands for at its own rounding: "3.4", "12.6" → [3.35, 12.65)."""

    def half(s: str) -> float:
        return 0.5 * 10.0 ** -(len(s.split(".")[1]) if "." in s else 0)

    return float(lo) - half(lo), float(hi) + half(hi)


def verdict(ok: dict[int, bool], why: dict[int, str] | None = None) -> str:
    n, k = len(ok), sum(ok.values())
    if k == n:
        return f"HOLDS on all {n} seeds"
    bad = [s for s, v in ok.items() if not v]
    detail = "; ".join(f"seed {s}: {why[s]}" if why and why.get(s) else f"seed {s}" for s in bad)
    return f"holds on {k} of {n} seeds (fails on {detail})"


def quoted_range(
    R: Runs, title: str, lab: str, key: str, lo: str, hi: str, unit: str, scale: float = 1.0,
    drags: list[str] | None = None, spec: str = ".2f", ratio_of: str | None = None,
) -> None:  # fmt: skip
    """A README range ("lo–hi unit") of ``key`` of run ``lab`` (times ``scale``; or, with
    ``ratio_of``, its ratio to that run's, minus 1) over ``drags``: per seed, and where it fails."""
    drags = R.have(*(R.drags if drags is None else drags))
    if not drags:
        print(f"- {title}: skipped (none of its drags run)")
        return

    def value(d: str, s: int) -> float:
        v = R.get(d, s, lab, key) * scale
        return v / (R.get(d, s, ratio_of, key) * scale) - 1.0 if ratio_of else v

    a, b = bounds(lo, hi)
    if ratio_of:
        a, b = a / 100.0, b / 100.0
    ok, why, per = {}, {}, []
    for s in R.seeds:
        vals = {d: value(d, s) for d in drags}
        out = {d: v for d, v in vals.items() if not a <= v < b}
        ok[s] = not out
        f = (lambda v: f"{100 * v:+.0f} %") if ratio_of else (lambda v: f"{v:{spec}}")
        why[s] = ", ".join(f"{d} {f(v)}" for d, v in out.items())
        per.append(f"{s}: {rng(list(vals.values()), spec) if not ratio_of else pct(list(vals.values()))}")
    allv = [value(d, s) for d in drags for s in R.seeds]
    inside = sum(a <= v < b for v in allv)
    over = rng(allv, spec) if not ratio_of else pct(allv)
    if ratio_of:
        quoted, unit = f"{float(lo):+.0f} % … {float(hi):+.0f} %", ""
    else:
        quoted = f"{lo} {unit}" if lo == hi else f"{lo}–{hi} {unit}"
    print(f"- {title} (README {quoted}): over {len(drags)} drags × {len(R.seeds)} seeds {over} {unit}".rstrip())
    print(f"    per seed: {'; '.join(per)}")
    print(f"    inside the quoted range on {inside} of {len(allv)} drag-seeds; {verdict(ok, why)}")


def pct(vals: list[float]) -> str:
    return f"{100 * min(vals):+.0f} % … {100 * max(vals):+.0f} %"


def summary(rows: list[dict], drags: list[str], seeds: list[int], labels: list[str]) -> None:
    R = Runs(rows, drags, seeds)
    print(f"\n== RMS path error, mm (columns: seeds {', '.join(map(str, seeds))}; * = the file's own seed) ==")
    for d in drags:
        own = R.by[(d, seeds[0], labels[0])]["own_seed"]
        print(f"{d} (file seed {own})")
        for lab in labels:
            cells = [f"{1e3 * R.get(d, s, lab, 'rms'):7.2f}{'*' if s == own else ' '}" for s in seeds]
            print(f"  {lab:<20s}" + "".join(cells))

    print("\n== the table itself: runs on a file's own seed against results/results.json ==")
    table_check(rows)

    print("\n== the README's claims over seeds ==")
    # passivity
    viol = sum(r["violations"] for r in rows)
    pm = max(abs(r["motor"]) for r in rows if r["law"] != "active")
    ok = {s: all(r["violations"] == 0 for r in rows if r["seed"] == s) for s in seeds}
    print(f"- Passivity: {viol} violations in {len(rows)} runs; max |motor work| of a passive law {pm:.3g} J; "
          f"{verdict(ok)}")  # fmt: skip

    # guidance levels
    quoted_range(R, "free RMS", "free", "rms", "17", "27", "mm", 1e3, spec=".1f")
    quoted_range(R, "impedance+cone RMS", "impedance+cone", "rms", "3.4", "12.6", "mm", 1e3)
    quoted_range(R, "active twin RMS", "active", "rms", "2.1", "3.2", "mm", 1e3)
    ok, why = {}, {}
    for s in seeds:
        bad = [
            d
            for d in drags
            if not R.get(d, s, "active", "rms") < R.get(d, s, "impedance+cone", "rms") < R.get(d, s, "free", "rms")
        ]
        ok[s], why[s] = not bad, ", ".join(bad)  # fmt: skip
    print(f"- ordering twin < impedance+cone < free on every drag: {verdict(ok, why)}")

    # predictive closes the gap
    below = {
        (d, s): R.get(d, s, "predictive+cone", "rms") <= R.get(d, s, "active", "rms") for d in drags for s in seeds
    }
    closes = R.have(*CLOSES)
    rest = [d for d in drags if d not in CLOSES]
    print(f"- predictive+cone at or below the twin's RMS on {sum(below.values())} of {len(below)} drag-seeds "
          f"(README: {', '.join(CLOSES)}; not figure_eight, square):")  # fmt: skip
    for d in drags:
        yes = [s for s in seeds if below[(d, s)]]
        ratios = [R.get(d, s, "predictive+cone", "rms") / R.get(d, s, "active", "rms") for s in seeds]
        print(f"    {d:<14s} at/below on seeds {yes or '—'}; predictive/twin {rng(ratios, '.3f')}")
    ok, why = {}, {}
    for s in seeds:
        miss = [d for d in closes if not below[(d, s)]]
        extra = [d for d in rest if below[(d, s)]]
        ok[s] = not miss and not extra
        why[s] = ", ".join([f"not at/below on {d}" for d in miss] + [f"also at/below on {d}" for d in extra])
    print(f"    the same drags as the README on each seed: {verdict(ok, why)}")
    quoted_range(R, "predictive+cone RMS on the five", "predictive+cone", "rms", "0.002", "1.5", "mm", 1e3,
                 drags=list(CLOSES), spec=".3f")  # fmt: skip
    passive = [lab for lab in labels if lab != "active"]
    best = {(d, s): min(R.get(d, s, lab, "rms") for lab in passive) / R.get(d, s, "active", "rms")
            for d in closes for s in seeds}  # fmt: skip
    a, b = bounds("0.001", "0.68")
    ok = {s: all(a <= best[(d, s)] < b for d in closes) for s in seeds}
    why = {s: ", ".join(f"{d} {best[(d, s)]:.3f}" for d in closes if not a <= best[(d, s)] < b) for s in seeds}
    if closes:
        print(f"- best passive / active on the five (README 0.001–0.68): {rng(list(best.values()), '.4f')}; "
              f"{verdict(ok, why)}")  # fmt: skip
    for d, um in (("base_arc", "8"), ("radial_line", "3")):
        if d in drags:
            v = [1e6 * R.get(d, s, "predictive+cone", "max") for s in seeds]
            a, b = bounds("0", um)
            ok = {s: 1e6 * R.get(d, s, "predictive+cone", "max") < b for s in seeds}
            why = {s: f"{1e6 * R.get(d, s, 'predictive+cone', 'max'):.1f} µm" for s in seeds}
            print(f"- predictive max path error on {d} (README within {um} µm): {rng(v, '.2f')} µm; {verdict(ok, why)}")
    for d, x in (("figure_eight", 2.79), ("square", 1.67)):
        if d in drags:
            r = {s: R.get(d, s, "predictive+cone", "rms") / R.get(d, s, "active", "rms") for s in seeds}
            ok = {s: v > 1.2 for s, v in r.items()}
            why = {s: f"{v:.2f}×" for s, v in r.items()}
            print(f"- predictive/twin on {d} (README {x}×, not within 1.2×): {rng(list(r.values()), '.2f')}×; "
                  f"per seed {', '.join(f'{s}: {v:.2f}×' for s, v in r.items())}; "
                  f"not within 1.2× {verdict(ok, why)}")  # fmt: skip

    # human work
    quoted_range(R, "predictive human work against impedance+cone's", "predictive+cone", "human", "-83", "18", "%",
                 ratio_of="impedance+cone")  # fmt: skip
    for d in R.have("base_arc", "radial_line"):
        p = {s: R.get(d, s, "predictive+cone", "human") for s in seeds}
        t = {s: R.get(d, s, "active", "human") for s in seeds}
        ok = {s: p[s] < t[s] for s in seeds}
        why = {s: f"{p[s]:.3f} J against the twin's {t[s]:.3f} J" for s in seeds}
        print(f"- predictive human work on {d}: {rng(list(p.values()), '.3f')} J, twin's "
              f"{rng(list(t.values()), '.3f')} J (README: below the twin's); below {verdict(ok, why)}")  # fmt: skip
    quoted_range(R, "predictive human work on base_arc, radial_line", "predictive+cone", "human", "0.05", "0.07", "J",
                 drags=["base_arc", "radial_line"], spec=".3f")  # fmt: skip
    quoted_range(R, "active twin human work", "active", "human", "0.05", "0.48", "J", spec=".3f")
    hw = {s: [R.get(d, s, lab, "human") for d in drags for lab in passive] for s in seeds}
    a, b = bounds("0.05", "7.2")
    ok = {s: all(a <= v < b for v in hw[s]) for s in seeds}
    why = {s: rng(hw[s], ".3f") + " J" for s in seeds}
    print(f"- every passive law's human work (README 0.05–7.2 J): {rng(sum(hw.values(), []), '.3f')} J; "
          f"per seed {'; '.join(f'{s}: {why[s]}' for s in seeds)}; inside {verdict(ok, why)}")  # fmt: skip

    # cone / geometric / naive
    def ratio(d: str, s: int, lab: str, key: str) -> float:
        return R.get(d, s, lab, key) / R.get(d, s, "impedance+cone", key)

    for d, x in (("figure_eight", "19.6"), ("s_curve", "9.5")):
        if d in drags:
            g = {s: 1e3 * R.get(d, s, "impedance+geometric", "rms") for s in seeds}
            c = {s: 1e3 * R.get(d, s, "impedance+cone", "rms") for s in seeds}
            ok = {s: g[s] >= DRIFT * c[s] for s in seeds}
            why = {s: f"{g[s]:.2f} against cone's {c[s]:.2f} mm ({g[s] / c[s]:.2f}×)" for s in seeds}
            print(f"- geometric drifts on {d} (README {x} mm): geometric {rng(list(g.values()))} mm, cone "
                  f"{rng(list(c.values()))} mm, per seed {', '.join(f'{s}: {g[s]:.2f}/{c[s]:.2f}' for s in seeds)}; "
                  f"≥ {DRIFT}× cone's {verdict(ok, why)}")  # fmt: skip
    if "figure_eight" in drags:
        d = "figure_eight"
        g = {s: R.get(d, s, "impedance+geometric", "progress") for s in seeds}
        c = {s: R.get(d, s, "impedance+cone", "progress") for s in seeds}
        ok = {s: g[s] < STALL * c[s] for s in seeds}
        why = {s: f"progress {g[s]:.3f} m against cone's {c[s]:.3f}" for s in seeds}
        print(f"- geometric's figure-eight progress stalls (README 0.06 m): "
              f"{rng(list(g.values()), '.3f')} m, cone {rng(list(c.values()), '.3f')} m, per seed "
              f"{', '.join(f'{s}: {g[s]:.3f}/{c[s]:.3f}' for s in seeds)}; below {STALL}× cone's "
              f"{verdict(ok, why)}")  # fmt: skip
    if "square" in drags:
        d = "square"
        r = {s: 1e3 * R.get(d, s, "impedance+naive", "rms") for s in seeds}
        p = {s: R.get(d, s, "impedance+naive", "progress") for s in seeds}
        c = {s: R.get(d, s, "impedance+cone", "progress") for s in seeds}
        ok = {s: p[s] < STALL * c[s] for s in seeds}
        why = {s: f"{r[s]:.2f} mm, progress {p[s]:.3f} m against cone's {c[s]:.3f}" for s in seeds}
        print(f"- naive stuck on the square (README 15.0 mm, progress 0.14 m): {rng(list(r.values()))} mm, progress "
              f"{rng(list(p.values()), '.3f')} m (cone {rng(list(c.values()), '.3f')} m); progress below {STALL}× "
              f"cone's {verdict(ok, why)}")  # fmt: skip
    stuck = {  # not claimed by the README: where else a translator drifts (geometric) or gets stuck (either)
        "impedance+geometric": [(d, s) for d in drags for s in seeds if d not in ("figure_eight", "s_curve")
                                and (ratio(d, s, "impedance+geometric", "rms") >= DRIFT
                                     or ratio(d, s, "impedance+geometric", "progress") < STALL)],
        "impedance+naive": [(d, s) for d in drags for s in seeds
                            if d != "square" and ratio(d, s, "impedance+naive", "progress") < STALL],
    }  # fmt: skip
    for lab, what in (("impedance+geometric", f"RMS ≥ {DRIFT}× or progress < {STALL}×"),
                      ("impedance+naive", f"progress < {STALL}×")):  # fmt: skip
        print(f"    elsewhere {lab} {what} cone's on: "
              + (", ".join(f"{d} s{s} ({ratio(d, s, lab, 'rms'):.2f}×, progress {R.get(d, s, lab, 'progress'):.3f})"
                           for d, s in stuck[lab]) or "none"))  # fmt: skip

    # the other laws
    quoted_range(R, "force RMS", "force+cone", "rms", "3.3", "13.8", "mm", 1e3)
    quoted_range(R, "force torques reachable", "force+cone", "exact", "12", "49", "% of steps", 100.0, spec=".1f")
    quoted_range(R, "damping RMS", "damping", "rms", "7.6", "10.6", "mm", 1e3)
    quoted_range(R, "damping torque reached on base_arc", "damping", "exact", "100", "100", "% of steps", 100.0,
                 drags=["base_arc"], spec=".1f")  # fmt: skip
    quoted_range(R, "damping torque reached elsewhere", "damping", "exact", "0.1", "6", "% of steps", 100.0,
                 drags=[d for d in drags if d != "base_arc"], spec=".1f")  # fmt: skip
    quoted_range(R, "direct RMS", "direct", "rms", "8.1", "14.2", "mm", 1e3)
    quoted_range(R, "velocity_field RMS", "velocity_field+cone", "rms", "8.2", "18", "mm", 1e3)
    if "s_curve" in drags:
        v = [f"{s}: {1e3 * R.get('s_curve', s, 'impedance+cone', 'rms'):.2f}" for s in seeds]
        print(f"- s_curve under impedance+cone by seed (README: bimodal, near 6.8 or near 9.3 mm): {', '.join(v)} mm")
    if "figure_eight" in drags:  # README: who was held, read from the progress column
        follow = ("free", "damping", "velocity_field+cone", "direct", "active")
        held = ("force+cone", "impedance+cone", "impedance+naive")
        groups = ((follow, "0.77–0.83"), (held, "0.36–0.37"), (("predictive+cone",), "−0.09; +0.38 on seed 0"))
        for group, quoted in groups:
            v = [R.get("figure_eight", s, lab, "progress") for lab in group for s in seeds]
            print(f"- figure-eight progress of {', '.join(group)} (README {quoted} m): {rng(v, '.3f')} m, every seed")


def table_check(rows: list[dict]) -> None:
    if not TABLE.exists():
        print(f"{TABLE.relative_to(ROOT)} not found: skipped")
        return
    ref = {(Path(m["file"]).stem.removeprefix("guided_"), m["law"], m["translator"]): m
           for m in json.loads(TABLE.read_text(encoding="utf-8"))}  # fmt: skip
    n, worst, bad = 0, 0.0, []
    for r in rows:
        if r["seed"] != r["own_seed"]:
            continue
        m = ref.get((r["drag"], r["law"], r["translator"]))
        if m is None:
            bad.append(f"{r['drag']} {r['label']}: no row")
            continue
        e, tt = m["energy_J"], m["torque_tracking"]
        want = {"rms": m["path_error_m"]["rms"], "max": m["path_error_m"]["max"], "progress": m["progress_m"],
                "human": e["human_work"], "motor": e["motor_work"], "tau_rms": tt["rms_error_Nm"] if tt else None,
                "exact": tt["exact_fraction"] if tt else None}  # fmt: skip
        n += 1
        for k, w in want.items():
            g = r[k]
            if (g is None) != (w is None):
                bad.append(f"{r['drag']} {r['label']} {k}: {g} against {w}")
                continue
            if g is None:
                continue
            d = abs(g - w) / max(abs(w), 1e-12)
            worst = max(worst, d)
            if d > 1e-6:
                bad.append(f"{r['drag']} {r['label']} {k}: {g:.6g} against {w:.6g}")
    if not n and not bad:
        print("no seed run equals a file's own seed: nothing to check")
        return
    drags = sorted({r["drag"] for r in rows if r["seed"] == r["own_seed"]})
    print(
        f"{n} runs on their file's own seed ({', '.join(drags)}): largest relative difference {worst:.2g}; "
        + ("all match the table" if not bad else "DIFFER: " + "; ".join(bad))
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5, help="sensor seeds 0 … N−1 (default 5)")
    ap.add_argument("--quick", action="store_true", help="2 seeds (0, 1)")
    ap.add_argument("--drags", help=f"comma-separated subset of {','.join(DRAGS)}")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--json", metavar="FILE", help="also write every run's figures to FILE")
    ap.add_argument("--from", dest="load", metavar="FILE", help="run nothing: the summary of a --json FILE")
    args = ap.parse_args()
    runs = plan()
    labels = [label(law, tr) for law, tr in runs]
    if args.load:
        rows = json.loads(Path(args.load).read_text(encoding="utf-8"))
        drags = [d for d in DRAGS if any(r["drag"] == d for r in rows)]
        seeds = sorted({r["seed"] for r in rows})
        print(f"{len(rows)} runs from {args.load}: {len(drags)} drags × {len(seeds)} seeds")
        summary(rows, drags, seeds, labels)
        return
    n = 2 if args.quick else args.seeds
    if n < 1:
        ap.error(f"--seeds: {n} found, expected at least 1")
    if args.jobs < 1:
        ap.error(f"--jobs: {args.jobs} found, expected at least 1")
    drags = DRAGS
    if args.drags:
        drags = [d.strip().removeprefix("guided_") for d in args.drags.split(",") if d.strip()]
        unknown = [d for d in drags if d not in DRAGS]
        if unknown or not drags:
            ap.error(f"--drags: {','.join(unknown) or repr(args.drags)} found, expected names among {','.join(DRAGS)}")
    seeds = list(range(n))
    steps = {d: Scenario.from_yaml(ROOT / "scenarios" / f"guided_{d}.yaml").steps for d in drags}
    jobs = [(d, s, law, tr) for d in drags for s in seeds for law, tr in runs]
    jobs.sort(key=lambda j: -COST.get(j[2], 0.3) * steps[j[0]])
    print(f"{len(jobs)} runs: {len(drags)} drags × {len(seeds)} seeds ({seeds[0]}–{seeds[-1]}) × {len(runs)} "
          f"laws/translators, realistic sensors, {args.jobs} processes", flush=True)  # fmt: skip
    t0 = time.perf_counter()
    rows = []
    with multiprocessing.Pool(args.jobs) as pool:
        for i, r in enumerate(pool.imap_unordered(run, jobs, chunksize=1), 1):
            rows.append(r)
            print(f"  [{i:3d}/{len(jobs)}] {r['drag']:<14s} seed {r['seed']}  {r['label']:<20s} rms "
                  f"{1e3 * r['rms']:6.2f} mm  {r['wall_s']:5.1f} s  ({time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)  # fmt: skip
    wall = time.perf_counter() - t0
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    summary(rows, drags, seeds, labels)
    cpu = sum(r["wall_s"] for r in rows)
    print(f"\nwall time {wall:.0f} s ({cpu:.0f} s of run time in {args.jobs} processes)")


if __name__ == "__main__":
    main()
