"""The ``pter-lab`` command line.

Exit codes: 0 done; 1 a simulation step that cannot be computed (the message says why and
when); 2 bad input of any kind (files, names, values, output files), always one line on
stderr and no traceback; 130 / 143 interrupted by SIGINT (Ctrl-C) / SIGTERM.

``run`` and ``compare`` check every output file before the run (a writable folder; ``--plot``
ends in .png, .pdf or .svg) and write each one to a temporary file in the same folder that
is renamed onto the name asked for only when the whole run is done: an interrupted or failed
run writes nothing and leaves existing files as they were. Long runs show progress on
stderr: a bar on a terminal, a line every 5 s otherwise.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pter_lab import __version__
from pter_lab.bundled import bundled
from pter_lab.config import Fields, plain_int
from pter_lab.errors import InputError
from pter_lab.output_files import Outputs
from pter_lab.signals import Terminated, sigterm_raises

# a source checkout's bundled paths (make serve, pip install -e); installed without the
# source, the folder `paths` where the command runs, else the wheel's copy (pter_lab.bundled)
DEFAULT_PATHS_DIR = bundled("paths")


NOTHING_WRITTEN = "no output written (existing files left as they were)"
"""What a failed or interrupted ``run`` / ``compare`` says of its outputs (they are renamed into
place only when the whole command has finished)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # usage errors are bad input too: exit 2, no traceback
        self.print_usage(sys.stderr)
        raise InputError("command line", "", message, "valid arguments (see --help)")


class _Stop(Exception):
    """End the command with ``code`` after printing ``message`` (one line) on stderr."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def _write_json(data) -> Callable[[Path], None]:
    def write(file: Path) -> None:
        file.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")

    return write


def _check_names(law: str | None, translator: str | None) -> None:
    from pter_lab.control import law_class
    from pter_lab.control.translators import TRANSLATORS

    if law is not None:
        law_class(law, "command line", "--law")
    if translator is not None and translator not in TRANSLATORS:
        raise InputError("command line", "--translator", repr(translator), "one of: " + ", ".join(TRANSLATORS))


def _check_translator_for(law: str, translator: str | None) -> None:
    from pter_lab.control import LAWS

    if translator is not None and not LAWS[law].uses_translator:
        takes = ", ".join(n for n, c in LAWS.items() if c.uses_translator)
        raise InputError("command line", "--translator", repr(translator),
                         f"no --translator: law {law!r} takes none (laws that take one: {takes})")  # fmt: skip


def _check_options_for(law: str, options: dict[str, float]) -> None:
    """Each option (a law parameter set by a flag) must be one the law declares: a flag the law
    would ignore is an error, as the same key in a scenario's ``params`` is."""
    from pter_lab.control import LAWS

    for key in options:
        if key not in {q.name for q in LAWS[law].params}:
            has = ", ".join(n for n, c in LAWS.items() if key in {q.name for q in c.params})
            raise InputError("command line", "--" + key.replace("_", "-"), f"an option of law {law!r}",
                             f"a law that has it ({has})")  # fmt: skip


def _step_error():
    """The physics' error for a step it cannot compute (if this version has one)."""
    from pter_lab.physics import dynamics

    return getattr(dynamics, "StepError", None) or type("NoStepError", (Exception,), {})


def run_scenario(file: str, law: str | None = None, translator: str | None = None, *, record: bool = False,
                 progress: bool = False, options: dict[str, float] | None = None,
                 parsed: tuple | None = None):  # fmt: skip
    """Load and run a scenario headless; returns (session, metrics). ``options`` override the
    controller's params (``--estimator``, ``--lag-compensation``: options of every law that reads the sensed state);
    ``parsed``: the file's ``(data, source)`` as already read (:func:`pter_lab.config.load_yaml`).

    Raises:
        InputError: a bad scenario, law or translator (also a translator for a law that
            takes none), or a recorded run longer than ``MAX_RECORDED_STEPS``.
    """
    from pter_lab.report import Progress, advance
    from pter_lab.scenario import Scenario
    from pter_lab.session import Session

    _check_names(law, translator)
    sc = Scenario.from_fields(Fields(*parsed)) if parsed is not None else Scenario.from_yaml(file)
    _check_translator_for(law or sc.controller.law, translator)
    _check_options_for(law or sc.controller.law, options or {})
    sc = sc.with_controller(law, translator)  # then the options, which are the run's law's
    if options:
        from dataclasses import replace

        sc = replace(sc, controller=replace(sc.controller, params={**sc.controller.params, **options}))
    if record:
        sc.check_recordable()
    session = Session.from_scenario(sc, record=record)
    steps = sc.steps
    cb = Progress(Path(file).name, steps) if progress else None
    t0 = time.perf_counter()
    try:
        advance(session, steps, cb)
    except _step_error() as exc:
        raise _Stop(1, f"simulation failed at t = {session.k * sc.dt:.6g} s (step {session.k + 1} of {steps}): "
                       f"{exc}; {NOTHING_WRITTEN}") from None  # fmt: skip
    except (KeyboardInterrupt, Terminated) as exc:
        raise _Interrupted(exc, session.k, steps) from None
    finally:
        if cb is not None:
            cb.close()
    wall = time.perf_counter() - t0
    return session, session.metrics(scenario=sc.name, wall_time=wall)


class _Interrupted(BaseException):
    def __init__(self, cause: BaseException, done: int | None = None, total: int | None = None) -> None:
        super().__init__()
        self.sigterm = isinstance(cause, Terminated)
        self.done = done
        self.total = total


def _inputs_of(scenarios) -> tuple[tuple[str, ...], dict[str, tuple]]:
    """The scenario files and the path and device files they name (no output may overwrite
    one), and each scenario file's ``(data, source)`` as read, so that the run checks and runs
    what was read here rather than reading it again (a 2 MB file took twice its load)."""
    from pter_lab.config import load_yaml, resolve
    from pter_lab.physics.device import BUILT_IN_DEVICES

    out = []
    parsed = {}
    for f in scenarios:
        out.append(str(f))
        try:
            data, source = load_yaml(f)
        except InputError:
            continue  # the run reports it when it loads the file
        parsed[str(f)] = (data, source)
        if isinstance(data, dict):
            for key in ("path", "device"):
                v = data.get(key)
                if isinstance(v, str) and v not in BUILT_IN_DEVICES:
                    out.append(str(resolve(v, source)))
    return tuple(out), parsed


def cmd_run(args) -> int:
    from pter_lab import report

    _check_names(args.law, args.translator)
    inputs, parsed = _inputs_of((args.scenario,))
    with Outputs(inputs) as out:
        out.reserve("--json", args.json)
        out.reserve("--trace", args.trace)
        fmt = report.check_plot_file(args.plot) if args.plot else None
        out.reserve("--plot", args.plot)
        options = {}
        if args.estimator is not None:
            options["estimator"] = float(args.estimator == "kalman")
        if args.lag_compensation is not None:
            options["lag_compensation"] = float(args.lag_compensation == "on")
        session, m = run_scenario(args.scenario, args.law, args.translator, record=bool(args.trace or args.plot),
                                  progress=True, options=options, parsed=parsed.get(str(args.scenario)))  # fmt: skip
        try:
            if args.json:
                out.write("--json", _write_json(m))
            if args.trace:
                out.write("--trace", lambda f: report.write_trace(session, f))
            if args.plot:
                out.write("--plot", lambda f: report.write_plot(session, f, report.title(m), fmt))
        except (KeyboardInterrupt, Terminated) as exc:  # while writing: the temporary files go
            raise _Interrupted(exc, m["steps"], m["steps"]) from None
        out.commit()
    print(report.summary(m))
    return 0


def _names(text: str | None, flag: str, known) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",")]
    if not any(names):
        raise InputError("command line", flag, repr(text), "one or more comma-separated names of: " + ", ".join(known))
    for i, n in enumerate(names):
        if not n:  # `free,,lock`: a name left out, or a comma too many
            raise InputError("command line", flag, repr(text), "comma-separated names, none empty")
        if n not in known:
            raise InputError("command line", flag, repr(n), "one of: " + ", ".join(known))
        if n in names[:i]:  # run twice, the rows would count twice in any reading of the table
            raise InputError("command line", flag, repr(text), f"each name once ({n!r} is given twice)")
    return names


def cmd_compare(args) -> int:
    from pter_lab.compare import compare, format_table
    from pter_lab.report import Progress

    laws, translators = _laws_arg(args.laws), _translators_arg(args.translators)
    from pter_lab.output_files import same_file

    for i, f in enumerate(args.scenarios):  # run twice, its rows would count twice (as a law given twice)
        twin = next((g for g in args.scenarios[:i] if same_file(f, g)), None)
        if twin is not None:
            raise InputError("command line", "SCENARIO", repr(f), f"each scenario once ({f!r} is {twin!r})")
    running: list[str] = []

    def progress(label: str, total: int) -> Progress:
        running.append(label)
        return Progress(label, total)

    inputs, parsed = _inputs_of(args.scenarios)
    with Outputs(inputs) as out:
        out.reserve("--json", args.json)
        try:
            rows = compare(args.scenarios, laws, translators, progress=progress, parsed=parsed)
        except _step_error() as exc:
            where = running[-1] if running else "a run"
            raise _Stop(1, f"simulation failed in {where}: {exc}; {NOTHING_WRITTEN}") from None
        except (KeyboardInterrupt, Terminated) as exc:
            raise _Interrupted(exc) from None
        if args.json:
            out.write("--json", _write_json(rows))
        out.commit()
    print(format_table(rows))
    return 0


def _laws_arg(text):
    from pter_lab.control import LAWS

    return _names(text, "--laws", LAWS)


def _translators_arg(text):
    from pter_lab.control.translators import TRANSLATORS

    return _names(text, "--translators", TRANSLATORS)


def cmd_paths_check(args) -> int:
    from pter_lab.capability_cli import device_from_flag
    from pter_lab.paths import check_path_files

    device = device_from_flag(args.device)
    code = 0
    for file in args.files:  # one at a time: a good file's line is a result (stdout), a bad one's an error
        bad, lines = check_path_files([file], device)
        for line in lines:
            if bad:
                print(_printable(f"pter-lab: error: {line}"), file=sys.stderr)
            else:
                print(_printable(line))
        code = max(code, bad)
    return code


def cmd_serve(args) -> int:
    from pter_lab.ui.serve_args import check_address

    check_address(args.host, args.port)  # before viser loads (~2 s): a bad --host/--port fails at once
    from pter_lab.config import check_file
    from pter_lab.ui.origin import check_allowed

    origins = check_allowed(args.allow_origin)

    for flag, value in (("--path", args.path), ("--scenario", args.scenario)):
        if value is not None:  # named by its flag, before viser loads
            check_file(value, "command line", flag)
    _check_names(args.law, args.translator)
    if args.law is not None:
        _check_translator_for(args.law, args.translator)
    elif args.scenario is not None and args.translator is not None:
        from pter_lab.scenario import Scenario

        _check_translator_for(Scenario.from_yaml(args.scenario).controller.law, args.translator)
    from pter_lab.ui.app import serve

    return serve(path=args.path, law=args.law, translator=args.translator, scenario=args.scenario, host=args.host,
                 port=args.port, paths_dir=args.paths_dir, replay=args.replay, physics=args.physics,
                 allow_origins=origins)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pter-lab", description="An interactive lab for the passive haptic interface P-TER.")
    p.add_argument("--version", action="version", version=f"pter-lab {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("serve", help="the browser lab")
    s.add_argument("--path", help="path file to start on (default: base_arc.yaml of --paths-dir)")
    s.add_argument("--law", help="control law (default: the scenario's, else impedance)")
    s.add_argument("--translator", help="torque translator (default: the scenario's, else cone)")
    s.add_argument("--scenario", help="scenario file to load (its device, path, law and script)")
    s.add_argument(
        "--paths-dir", default=str(DEFAULT_PATHS_DIR), help="the folder the browser may list, load and save paths in"
    )
    s.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1: this machine only)")
    s.add_argument("--port", type=plain_int, default=8080,
                   help="TCP port (default: 8080; 0: any free port; a busy port: the next free one)")  # fmt: skip
    s.add_argument("--replay", metavar="FILE",
                   help="open on a replay: a trace (.csv, from run --trace) or a scenario/recording/trial (.yaml)")
    s.add_argument("--physics", choices=("process", "thread"), default="process",
                   help="where the 1 kHz physics runs: its own process (default) or a thread of the web server")
    s.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="a page origin (http(s)://host[:port]) that may connect besides the lab's own page, e.g. a "
                        "reverse proxy's; repeatable")  # fmt: skip
    s.set_defaults(func=cmd_serve)

    r = sub.add_parser("run", help="run a scenario headless")
    r.add_argument("scenario")
    r.add_argument("--law")
    r.add_argument("--translator")
    r.add_argument("--json", metavar="OUT", help="write the metrics JSON")
    r.add_argument("--trace", metavar="OUT.csv", help="write one row per step")
    r.add_argument("--plot", metavar="OUT.png", help="write a figure: .png, .pdf or .svg (needs matplotlib)")
    r.add_argument("--estimator", choices=("filter", "kalman"),
                   help="state estimator of the law (default: the scenario's, else kalman)")
    r.add_argument("--lag-compensation", choices=("on", "off"),
                   help="invert the coil lag in the law's commands (default: the scenario's, else off)")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("compare", help="one table of metrics, law by law")
    c.add_argument("scenarios", nargs="+")
    c.add_argument("--laws", help="comma-separated law names (default: the scenario's own)")
    c.add_argument("--translators", help="comma-separated translator names (default: the scenario's own, else cone)")
    c.add_argument("--json", metavar="OUT", help="write the rows as JSON")
    c.set_defaults(func=cmd_compare)

    pa = sub.add_parser("paths", help="path files")
    psub = pa.add_subparsers(dest="paths_command", required=True, parser_class=_Parser)
    chk = psub.add_parser("check", help="validate path files against the device workspace")
    chk.add_argument("files", nargs="+")
    from pter_lab.capability_cli import DEVICE_HELP

    chk.add_argument("--device", default="default", help=DEVICE_HELP)
    chk.set_defaults(func=cmd_paths_check)

    from pter_lab.study.cli import add_parser as add_study_parser

    add_study_parser(sub)
    from pter_lab.capability_cli import add_parser as add_capability_parser

    add_capability_parser(sub)
    return p


def _printable(text: str) -> str:
    """``text`` printable on any stream: a file name's undecodable bytes (lone surrogates) as
    \\udcff escapes, not a UnicodeEncodeError in place of the message."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    try:
        args = build_parser().parse_args(argv)
        if args.command in ("run", "compare", "study"):
            with sigterm_raises():
                return int(args.func(args) or 0)
        return int(args.func(args) or 0)
    except InputError as err:
        print(_printable(f"pter-lab: error: {err}"), file=sys.stderr)
        return 2
    except _Stop as stop:
        print(_printable(f"pter-lab: error: {stop}"), file=sys.stderr)
        return stop.code
    except _Interrupted as stop:
        where = f" after {stop.done} of {stop.total} steps" if stop.done is not None else ""
        name = "SIGTERM" if stop.sigterm else "SIGINT"
        print(f"pter-lab: interrupted by {name}{where}: {NOTHING_WRITTEN}",
              file=sys.stderr)  # fmt: skip
        return 143 if stop.sigterm else 130
    except (KeyboardInterrupt, Terminated) as exc:
        sigterm = isinstance(exc, Terminated)
        print(f"pter-lab: interrupted by {'SIGTERM' if sigterm else 'SIGINT'}", file=sys.stderr)
        return 143 if sigterm else 130
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:  # e.g. `pter-lab compare ... | head -3`
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keep the interpreter's exit flush quiet
        return 1


def entry() -> None:
    """The ``pter-lab`` program: :func:`main` on ``sys.argv``, then exit with its code.

    A Ctrl-C that lands once the interpreter is tearing its modules down is ignored: CPython
    stops handling signals before that teardown (0.1–0.6 s with numba, scipy and matplotlib
    loaded), so SIGINT's default action killed the process there, silently and with status
    130, after a command that had finished and written everything (a study's whole outputs)."""
    atexit.register(_ignore_sigint)  # registered first, so it runs last: after the other atexit work
    sys.exit(main())


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # (CPython leaves an ignored signal ignored)


if __name__ == "__main__":
    entry()
