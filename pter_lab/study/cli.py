"""The ``pter-lab study`` subcommand (added to the main parser by :func:`add_parser`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from pter_lab.config import plain_float, plain_int
from pter_lab.errors import InputError
from pter_lab.signals import Terminated

MAX_WORKERS = 256
"""Most worker processes of ``--workers`` (a LocalCluster on this machine)."""

USAGE = """pter-lab study STUDY.yaml [--out DIR] [--workers N | --scheduler ADDRESS] [--users N] [--duration S]
                       [--engine scalar|batch] [--replace] [--quiet]
       pter-lab study export RESULTS_CSV ROW --out SCENARIO.yaml"""


EXPORT_DESCRIPTION = """Write row ROW of a study's results.csv as a scenario file: the trial's device, path, law,
translator, parameters, sensors, seeds and simulated user, so that `pter-lab run SCENARIO.yaml` and
`pter-lab serve --scenario SCENARIO.yaml` replay that trial exactly (its metrics are the row's)."""


def _export_parser() -> argparse.ArgumentParser:
    """The help of ``study export`` (the arguments are read by :func:`_export`)."""
    e = argparse.ArgumentParser(prog="pter-lab study export", usage=USAGE.splitlines()[-1].strip(),
                                description=EXPORT_DESCRIPTION)  # fmt: skip
    e.add_argument("results", metavar="RESULTS_CSV", help="a study's results.csv (OUT/results.csv)")
    e.add_argument("row", metavar="ROW", help="the trial's number in the `row` column (0, 1, 2, ...)")
    e.add_argument("--out", metavar="SCENARIO.yaml", required=True, help="the scenario file to write")
    return e


class _Help(argparse.Action):
    """``-h``: the help of ``study export`` after ``export``, otherwise the study's."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        (_export_parser() if getattr(namespace, "study", None) == "export" else parser).print_help()
        parser.exit()


def add_parser(sub) -> None:
    s = sub.add_parser(
        "study",
        help="a simulated user study: conditions × users × paths, with statistics",
        usage=USAGE,
        description="Run a study file (or `export` one of its trials as a scenario: `study export --help`).",
        add_help=False,
    )
    s.add_argument("-h", "--help", action=_Help, help="show this help message and exit")
    s.add_argument("study", metavar="STUDY.yaml", help="the study file, or `export`")
    s.add_argument("rest", nargs="*", metavar="ARG", help="for export: RESULTS_CSV ROW")
    s.add_argument("--out", help="output folder (default: out/<study file name>); for export: the scenario file")
    s.add_argument("--workers", type=plain_int,
                   help=f"run on a local Dask cluster of N worker processes (at most {MAX_WORKERS})")  # fmt: skip
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster (tcp://host:8786)")
    s.add_argument("--users", type=plain_int, help="override the number of users (e.g. a quick look)")
    s.add_argument("--duration", type=plain_float, help="override the trial duration (s)")
    s.add_argument("--engine", choices=("scalar", "batch"), default="scalar",
                   help="run each chunk trial by trial on the scalar session (default, the reference) or as one "
                        "batch session (the same rows: to the bit with numba, the fast extra; to 1e-9 "
                        "relative without)")  # fmt: skip
    s.add_argument("--replace", action="store_true",
                   help="replace the results of another study in the output folder (a folder whose summary.json names "
                        "another study file, or with a study's output files that no summary names; refused without "
                        "this)")  # fmt: skip
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(func=cmd_study)


def _check_out(out: Path, source: str, given: bool) -> None:
    """``out`` holds no other study's results (its ``summary.json`` names another study file):
    else an :class:`InputError` asking for another folder (or ``--replace``). The default
    ``out/<stem>`` is shared by study files of one name in two folders; a typed ``--out`` can
    name another study's folder by mistake. Either would overwrite results that took hours."""
    from pter_lab.study.outputs import read_summary
    from pter_lab.study.run import OUTPUT_FILES

    theirs = read_summary(out).get("source_path")  # resolved when written (a `source` is as typed)
    if theirs == os.path.realpath(source):
        return
    if isinstance(theirs, str):
        what = f"the results of {theirs[:300]!r}"
    else:  # results that no readable summary names: not replaced either
        mine = [name for name in OUTPUT_FILES if os.path.isfile(out / name)]  # (a folder there: named as such later)
        if not mine:  # nothing, or only chunks (an interrupted study's: they stay, reused by their trials), or
            return  # files no study writes (left alone)
        what = (f"{', '.join(mine)} but no summary.json that names its study (missing, unreadable, not a study's, "
                "or from before summaries named their study file)")
    if given:
        raise InputError("command line", "--out", f"{out}, which holds {what}",
                         "a folder for this study (or --replace, to replace those results with this "
                         "study's)")  # fmt: skip
    raise InputError("command line", "--out", f"nothing, so {out}, which holds {what}",
                     "an --out folder for this study (the default is the study file's name; or --replace)")  # fmt: skip


def cmd_study(args: argparse.Namespace) -> int:
    if args.study == "export":
        return _export(args)
    if args.rest:
        raise InputError("command line", "study", " ".join(args.rest), "one study file (or `study export ...`)")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("command line", "--workers", args.workers, "either --workers or --scheduler, not both")
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise InputError("command line", "--workers", args.workers, f"an integer from 1 to {MAX_WORKERS}")
    from pter_lab.physics.dynamics import StepError
    from pter_lab.study.run import run_study
    from pter_lab.study.runner import ClusterLost
    from pter_lab.study.spec import StudySpec

    if args.out is not None and not args.out.strip():  # (an empty --out read as none: the default folder)
        raise InputError("command line", "--out", repr(args.out), "the folder to write the results in")
    spec = StudySpec.from_yaml(args.study).with_overrides(users=args.users, duration=args.duration)
    out = Path(args.out) if args.out else Path("out") / Path(args.study).stem
    if not args.replace:
        _check_out(out, spec.source, given=bool(args.out))
    try:
        summary = run_study(spec, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                            engine=args.engine)  # fmt: skip
    except StepError as exc:  # as `run` says it (exit 1); the chunks that finished are kept
        print(f"pter-lab study: simulation failed in {exc}; finished chunks are kept in {out / 'chunks'} (this "
              "one fails again until its trials change)", file=sys.stderr)  # fmt: skip
        return 1
    except ClusterLost as exc:
        print(f"pter-lab study: {exc}; finished chunks are kept in {out / 'chunks'} — rerun the same command "
              "(on a cluster with workers) to resume", file=sys.stderr)  # fmt: skip
        return 1
    except (KeyboardInterrupt, Terminated) as exc:
        name = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
        print(f"\npter-lab study: interrupted by {name}; finished chunks are kept in {out / 'chunks'} — rerun the same "
              "command to resume", file=sys.stderr)  # fmt: skip
        return 143 if isinstance(exc, Terminated) else 130
    print((out / "report.md").read_text(encoding="utf-8"))
    figs = ", ".join(summary.get("figures") or []) or "none (matplotlib not installed, or it does not import)"
    if summary.get("figures_removed"):  # an earlier run's, which would show other results
        figs += f"; removed the earlier run's {', '.join(summary['figures_removed'])}"
    print(f"wrote {out}/results.csv, summary.json, report.md; figures: {figs}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from pter_lab.study.export import export_row

    if len(args.rest) != 2:
        raise InputError("command line", "study export", " ".join(args.rest) or "nothing", "RESULTS_CSV ROW")
    if not args.out:
        raise InputError("command line", "--out", "nothing", "the scenario file to write (--out scenario.yaml)")
    for flag in ("workers", "scheduler", "users", "duration", "quiet"):  # a study's flags: export would ignore them
        if getattr(args, flag) not in (None, False):
            raise InputError("command line", f"--{flag}", str(getattr(args, flag)),
                             "no study flag with `study export` (the row's trial is written as it ran)")  # fmt: skip
    if args.engine != "scalar":
        raise InputError("command line", "--engine", args.engine, "no study flag with `study export`")
    results, row = args.rest
    if not (row.isascii() and row.isdigit()) or (len(row) > 1 and row[0] == "0") or len(row) > 9:
        raise InputError("command line", "ROW", repr(row), "a row number as in the `row` column (0, 1, 2, ...)")
    n = int(row)
    other = export_row(results, n, args.out).other_software
    print(f"wrote {args.out}: replay it with `pter-lab run {args.out}`")
    if other is not None:  # the trial is written as it ran; its replay runs today's model
        print(f"pter-lab study export: the study's rows were computed by {other}: the replay runs this code's "
              "model and may differ from the row", file=sys.stderr)  # fmt: skip
    return 0
