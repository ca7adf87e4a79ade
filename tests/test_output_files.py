"""Every output follows one rule (pter_lab.output_files): a new or regular file, never an
input, written beside and renamed when complete; an existing file keeps its permissions; a
failed write leaves what was there whole and no temporary file behind."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from pter_lab.cli import main
from pter_lab.errors import InputError
from pter_lab.output_files import Outputs, check_target, entry_kind, same_file
from tests.test_study_hardening import tiny, write

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "lock_holds.yaml"


def _short_scenario(tmp_path: Path) -> Path:
    text = SCENARIO.read_text(encoding="utf-8")
    sc = tmp_path / "s.yaml"
    sc.write_text(text.replace("path: ../paths/", f"path: {REPO}/paths/"), encoding="utf-8")
    return sc


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_kinds_of_entries(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    assert entry_kind(f) == "file" and entry_kind(tmp_path) == "a folder" and entry_kind(fifo) == "a special file"
    assert entry_kind(tmp_path / "nowhere") == "nothing" and entry_kind(tmp_path / "dangling") == "nothing"
    assert entry_kind("/dev/null") == "a special file" and entry_kind("a\0b").startswith("unreadable")


def test_same_file_sees_links_and_spellings(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    (tmp_path / "sub").mkdir()
    (tmp_path / "link").symlink_to(f)
    os.link(f, tmp_path / "hard")
    for other in (tmp_path / "sub" / ".." / "f", tmp_path / "link", tmp_path / "hard"):
        assert same_file(f, other)
    assert same_file(tmp_path / "new", tmp_path / "sub" / ".." / "new")  # neither exists yet
    assert not same_file(f, tmp_path / "new") and not same_file(f, "a\0b")


@pytest.mark.parametrize("make, words", [
    (lambda d: d, ["(a folder)", "not a folder"]),
    (lambda d: (os.mkfifo(d / "p"), d / "p")[1], ["(not a regular file)", "not a device, FIFO or socket"]),
    (lambda d: d / "no" / "f.json", ["no folder", "a file in an existing folder"]),
    (lambda d: d / "in.yaml", ["a file other than the scenario"]),
])  # fmt: skip
def test_check_target_refuses_what_may_not_be_written(tmp_path, make, words):
    (tmp_path / "in.yaml").write_text("x")
    target = make(tmp_path)
    with pytest.raises(InputError) as exc:
        check_target("--json", target, {str(tmp_path / "in.yaml"): "the scenario"})
    text = str(exc.value)
    assert "--json" in text and all(w in text for w in words), text


def test_a_temporary_file_keeps_the_target_suffix_and_goes_on_discard(tmp_path):
    with Outputs() as out:
        tmp = out.reserve("--plot", tmp_path / "fig.svg")
        assert tmp.parent == tmp_path and tmp.name.startswith(".fig.svg.") and tmp.suffix == ".svg"
        with pytest.raises(InputError, match="other than the one --plot writes"):
            out.reserve("--json", tmp_path / "fig.svg")
    assert _listing(tmp_path) == []  # never committed: nothing left


def test_an_existing_output_keeps_its_permissions_a_new_one_gets_plain_ones(tmp_path):
    sc = _short_scenario(tmp_path)
    mine = tmp_path / "mine.json"
    mine.write_text("{}")
    os.chmod(mine, 0o600)
    assert main(["run", str(sc), "--json", str(mine)]) == 0
    assert stat.S_IMODE(mine.stat().st_mode) == 0o600 and mine.read_text().startswith("{\n")
    fresh, plain = tmp_path / "fresh.json", tmp_path / "plain"
    plain.write_text("x")
    assert main(["run", str(sc), "--json", str(fresh)]) == 0
    assert stat.S_IMODE(fresh.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_a_study_whose_outputs_fail_to_write_keeps_the_previous_ones_whole(tmp_path, capsys, monkeypatch):
    from pter_lab.study import outputs

    f = write(tmp_path, tiny())
    out = tmp_path / "o"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    before = {n: (out / n).read_bytes() for n in ("results.csv", "summary.json", "report.md")}
    listing = _listing(out)
    capsys.readouterr()

    def full(summary):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs, "report_markdown", full)
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "report.md" in err and "No space left on device" in err and "Traceback" not in err
    assert {n: (out / n).read_bytes() for n in before} == before  # results.csv was written, not renamed
    assert _listing(out) == listing  # no temporary file left


def test_capability_writes_its_figure_through_a_temporary_file(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "map.svg"
    out.write_text("old")
    os.chmod(out, 0o640)
    assert main(["capability", "--out", str(out), "--grid", "4"]) == 0
    assert out.read_text(encoding="utf-8").lstrip().startswith("<?xml") and _listing(tmp_path) == ["map.svg"]
    assert stat.S_IMODE(out.stat().st_mode) == 0o640
    dev = tmp_path / "dev.svg"
    dev.write_text((REPO / "pter_lab" / "data" / "pter.yaml").read_text())
    assert main(["capability", "--out", str(dev), "--device", str(dev)]) == 2
    assert "the device file" in capsys.readouterr().err


def test_a_released_output_leaves_no_file_and_the_old_one_alone(tmp_path):
    old = tmp_path / "ci.png"
    old.write_bytes(b"old")
    with Outputs() as out:
        out.reserve("--out", old, key="ci.png")
        out.reserve("--out", tmp_path / "r.csv", key="r.csv")
        out.write("r.csv", lambda f: f.write_text("x"))
        out.release("ci.png")
        out.commit()
    assert old.read_bytes() == b"old" and (tmp_path / "r.csv").read_text() == "x"
    assert _listing(tmp_path) == ["ci.png", "r.csv"]


def test_a_study_that_draws_no_figures_commits_none_and_removes_old_ones(tmp_path, monkeypatch, capsys):
    """Without matplotlib write_figures draws nothing: its reserved files are released, so no
    empty ci.png is committed, and an earlier run's figures, which show other results, are
    removed (not left beside the new report), and the run says so."""
    from pter_lab.study import outputs

    f, out = _earlier_run(tmp_path)
    capsys.readouterr()
    monkeypatch.setattr(outputs, "write_figures", lambda summary, files: [])
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "figures: none (matplotlib not installed, or it does not import); removed the earlier run's ci.png" in said
    assert _listing(out) == ["chunks", "report.md", "results.csv", "summary.json"]


def test_an_output_through_a_link_writes_the_link_s_file_and_keeps_the_link(tmp_path):
    """`--json lk/link.json` where link.json → real.json: real.json gets the metrics (as a
    plain overwrite through the link would), and the link stays a link; a link to an input is
    refused as the input itself is."""
    sc = _short_scenario(tmp_path)
    (tmp_path / "lk").mkdir()
    real = tmp_path / "real.json"
    real.write_text('{"old": true}\n')
    link = tmp_path / "lk" / "link.json"
    link.symlink_to(real)
    assert main(["run", str(sc), "--json", str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert '"energy_J"' in real.read_text() and _listing(tmp_path / "lk") == ["link.json"]
    dangling = tmp_path / "lk" / "new.json"
    dangling.symlink_to(tmp_path / "made.json")
    assert main(["run", str(sc), "--json", str(dangling)]) == 0
    assert dangling.is_symlink() and '"energy_J"' in (tmp_path / "made.json").read_text()
    to_input = tmp_path / "lk" / "in.json"
    to_input.symlink_to(sc)
    before = sc.read_text()
    assert main(["run", str(sc), "--json", str(to_input)]) == 2 and sc.read_text() == before


_FAKE_PYPLOT = '''"""A compiled extension's import that Ctrl-C lands in: it comes out as ImportError."""
import os, signal, time

try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.5)
except KeyboardInterrupt:
    raise ImportError("initialization failed") from KeyboardInterrupt()
'''


def _with_stand_in_matplotlib(tmp_path: Path, init: str, pyplot: str = "") -> dict:
    """An environment whose matplotlib is the stand-in written under ``tmp_path``."""
    fake = tmp_path / "fake" / "matplotlib"
    (fake / "backends").mkdir(parents=True)
    (fake / "__init__.py").write_text(init, encoding="utf-8")
    (fake / "pyplot.py").write_text(pyplot, encoding="utf-8")
    (fake / "tri.py").write_text("", encoding="utf-8")
    (fake / "backends" / "__init__.py").write_text("", encoding="utf-8")
    (fake / "backends" / "backend_agg.py").write_text("", encoding="utf-8")
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "fake"), str(REPO)])}


def _earlier_run(tmp_path: Path) -> tuple[Path, Path]:
    """A tiny study run once into ``o`` (its summary names it: a rerun resumes there), its
    ci.png then b"earlier figure"; returns (study file, out folder)."""
    f = write(tmp_path, tiny())
    out = tmp_path / "o"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    (out / "ci.png").write_bytes(b"earlier figure")
    return f, out


def _study_with(env: dict, tmp_path: Path):
    import subprocess
    import sys

    f, out = _earlier_run(tmp_path)
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(out), "--quiet"],
                       env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    return r, out


def test_a_link_to_a_pipe_is_refused_by_the_name_typed(tmp_path, capsys):
    """`--json /dev/stdout` with stdout a pipe (a link to a FIFO): refused as not a regular file,
    named as typed (it read `found '/proc/123/fd/pipe:[…]', expected a writable file`)."""
    sc = _short_scenario(tmp_path)
    os.mkfifo(tmp_path / "fifo")
    link = tmp_path / "stdout"
    link.symlink_to(tmp_path / "fifo")
    assert main(["run", str(sc), "--json", str(link)]) == 2
    err = capsys.readouterr().err
    assert f"--json: found {str(link)!r} (not a regular file), expected a regular file" in err, err


def test_a_ctrl_c_within_the_figures_import_stops_the_study_and_keeps_the_earlier_figures(tmp_path):
    """A Ctrl-C that lands inside matplotlib's import (a compiled extension turns it into
    ImportError) was taken for "matplotlib not installed": the run went on, removed the earlier
    run's figures and said they were removed for want of matplotlib. The import now holds the
    signal to its end: the study stops as on any Ctrl-C (exit 130, one line), and the earlier
    figures stay. (Here a stand-in matplotlib whose pyplot sends itself SIGINT.)"""
    env = _with_stand_in_matplotlib(tmp_path, "rcParams = {}\n\ndef use(backend):\n    pass\n", _FAKE_PYPLOT)
    r, out = _study_with(env, tmp_path)
    assert r.returncode == 130, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "interrupted by SIGINT" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "not installed" not in r.stdout + r.stderr
    assert (out / "ci.png").read_bytes() == b"earlier figure"


def test_a_matplotlib_that_does_not_import_is_no_matplotlib(tmp_path):
    """Installed but broken (e.g. built against another numpy): `run --plot` is refused before
    the run, and a study writes its results without figures, as without matplotlib (it crashed
    after the run, and the study lost its report)."""
    import subprocess
    import sys

    env = _with_stand_in_matplotlib(tmp_path, "raise ImportError('built against another numpy')\n")
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "run", str(_short_scenario(tmp_path)), "--plot",
                        str(tmp_path / "p.png")], env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 2 and "--plot" in r.stderr and "matplotlib installed" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    r, out = _study_with(env, tmp_path)
    assert r.returncode == 0 and "figures: none (matplotlib not installed, or it does not import)" in r.stdout, r.stderr
    assert (out / "report.md").is_file() and not (out / "ci.png").exists()


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_signals_held_deliver_the_first_signal_after_the_block(signame):
    import signal
    import time

    from pter_lab.signals import Terminated, signals_held, sigterm_raises

    signum = getattr(signal, signame)
    done = []
    with sigterm_raises(), pytest.raises(KeyboardInterrupt if signame == "SIGINT" else Terminated):
        with signals_held():
            os.kill(os.getpid(), signum)
            time.sleep(0.05)  # a handler would have raised here
            done.append("the block ran to its end")
    assert done == ["the block ran to its end"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_signals_held_outside_the_main_thread_leaves_signals_alone():
    """There handlers cannot be set: nothing is held, and an error of the block carries no
    unrelated context (it carried "signal only works in main thread")."""
    import signal
    import threading

    from pter_lab.signals import signals_held

    seen: list[BaseException] = []

    def work():
        try:
            with signals_held():
                raise RuntimeError("the block's own error")
        except RuntimeError as exc:
            seen.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join(10)
    assert len(seen) == 1 and seen[0].__context__ is None
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
