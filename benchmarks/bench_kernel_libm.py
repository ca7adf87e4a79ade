"""How much of the compiled physics kernel's time is the C library's sines and cosines.

The kernel (``pter_lab/batch/compiled_step.py``) calls ``math.sin`` / ``math.cos`` as the
scalar core does, so that both give the same bits. To see what those calls cost, this script
times the kernel on the calls one session step of a study batch makes, and then a copy of the
kernel (written to a temporary folder, never used elsewhere) in which every ``math.sin`` /
``math.cos`` is a two-term polynomial: the copy's numbers are wrong, its time is that of the
kernel without libm. The difference is the share of the trigonometry. Printed per call
(the device step, the Kalman estimator's prediction, and for ``predictive`` its candidates).

    python benchmarks/bench_kernel_libm.py [--law predictive --translator cone] [--members 200]

Needs numba (the ``fast`` extra). CPU-bound, single-threaded; the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))


def captured_calls(members: int, law: str, translator: str | None, warm: int) -> list[list]:
    """The arguments of every kernel call of one session step (after ``warm`` steps) of a batch
    of ``members`` bundled-study members under ``law``."""
    from bench_batch import captured_kernel_calls
    from bench_study_engines import study_session

    s = study_session(members, law, translator)
    for _ in range(warm):
        s.step()
    return captured_kernel_calls(s)


def no_libm_copy(folder: Path):
    """The kernel module with every math.sin / math.cos replaced by a polynomial (wrong numbers)."""
    src = (ROOT / "pter_lab" / "batch" / "compiled_step.py").read_text(encoding="utf-8")
    fake = src.replace("math.sin(", "_poly_sin(").replace("math.cos(", "_poly_cos(")
    anchor = "@inlined\ndef _finite(x):"
    assert anchor in fake, "the kernel's layout changed: update this script"
    fake = fake.replace(anchor, "@inlined\ndef _poly_sin(x):\n    return x - x * x * x / 6.0\n\n\n"
                                "@inlined\ndef _poly_cos(x):\n    return 1.0 - 0.5 * x * x\n\n\n" + anchor, 1)
    path = folder / "kernel_without_libm.py"
    path.write_text(fake, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("kernel_without_libm", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def best_ms(fn, args, repeat: int) -> float:
    fn(*args)  # compiled, warm
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t)
    return min(ts) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", default="predictive")
    ap.add_argument("--translator", default="cone")
    ap.add_argument("--members", type=int, default=200)
    ap.add_argument("--warm", type=int, default=300, help="session steps before the captured one")
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    from pter_lab.batch import compiled_step

    if not compiled_step.enabled():
        sys.exit("bench_kernel_libm: needs numba (pip install 'pter-lab[fast]') and PTER_LAB_COMPILED unset")
    tr = None if args.translator in ("", "none") else args.translator
    calls = captured_calls(args.members, args.law, tr, args.warm)
    with tempfile.TemporaryDirectory() as tmp:
        fake = no_libm_copy(Path(tmp))
        print(f"{args.law}{'+' + tr if tr else ''}, {args.members} bundled-study members, step {args.warm + 1}; "
              f"best of {args.repeat} (ms)")  # fmt: skip
        total_real = total_fake = 0.0
        for k, c in enumerate(calls):
            real = best_ms(compiled_step.step_members, c, args.repeat)
            kernel_rows = ~c[-1]  # the kernel's own passes (before the copy overwrites them)
            passes = c[-2][kernel_rows].mean() if kernel_rows.any() else float("nan")
            poly = best_ms(fake.step_members, c, args.repeat)
            fake_rows = ~c[-1]  # the copy's work must be the same for the difference to mean anything
            fake_passes = c[-2][fake_rows].mean() if fake_rows.any() else float("nan")
            total_real += real
            total_fake += poly
            print(f"  call {k}: {len(c[10]):5d} rows, {passes:.2f} passes a row ({fake_passes:.2f} and "
                  f"{fake_rows.sum() - kernel_rows.sum():+d} rows settled without libm): kernel {real:.3f}, "
                  f"without libm {poly:.3f}: sin/cos {100 * (real - poly) / real:.0f} %")  # fmt: skip
        print(f"  the step's calls: kernel {total_real:.3f}, without libm {total_fake:.3f}: sin/cos "
              f"{100 * (total_real - total_fake) / total_real:.0f} % of the kernel")  # fmt: skip


if __name__ == "__main__":
    main()
