"""An installed wheel carries the bundled paths, scenarios and studies, and finds them."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import yaml

from pter_lab import bundled

REPO = Path(__file__).resolve().parent.parent
FOLDERS = ("paths", "scenarios", "studies")


def test_the_bundled_folders_are_the_checkouts_then_the_working_folders_then_the_installed_copy(
    tmp_path, monkeypatch
):
    share, work, site = tmp_path / "share", tmp_path / "work", tmp_path / "site-packages"
    for d in (share / "paths", work, site):
        d.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setattr(bundled, "SHARE", share)
    assert bundled.bundled("paths") == REPO / "paths"  # this checkout
    monkeypatch.setattr(bundled, "CHECKOUT", site)  # installed: no paths/ beside the package
    assert bundled.bundled("paths") == share / "paths"
    (work / "paths").mkdir()  # a folder of one's own where the command runs comes first
    assert bundled.bundled("paths") == Path("paths")
    assert bundled.bundled("studies") == Path("studies")  # nowhere: the caller says so


def test_the_wheel_holds_every_bundled_file_in_the_checkouts_layout(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / f, src / f)
    for d in ("pter_lab", *FOLDERS):
        shutil.copytree(REPO / d, src / d, ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "dist"), str(src)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (wheel,) = (tmp_path / "dist").glob("pter_lab-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    share = next(n.split("share/pter-lab/")[0] for n in names if "share/pter-lab/" in n) + "share/pter-lab/"
    for d in FOLDERS:
        for f in (REPO / d).glob("*.yaml"):
            assert f"{share}{d}/{f.name}" in names, f"{d}/{f.name} is not in the wheel"
    # the files' relative references hold in the installed layout
    for f in (REPO / "scenarios").glob("*.yaml"):
        ref = yaml.safe_load(f.read_text())["path"]
        assert f"{share}scenarios/{ref}".replace("scenarios/../", "") in names, (f.name, ref)
    for ref in yaml.safe_load((REPO / "studies" / "passive_laws.yaml").read_text())["paths"]:
        assert f"{share}studies/{ref}".replace("studies/../", "") in names, ref


def test_the_bundled_guided_drags_are_what_their_generator_writes():
    """scenarios/guided_*.yaml are generated (tools/make_scenarios.py): ``--check`` writes
    nothing and finds every file as the generator would write it."""
    repo = Path(__file__).resolve().parent.parent
    before = {f: f.stat().st_mtime_ns for f in (repo / "scenarios").glob("guided_*.yaml")}
    done = subprocess.run([sys.executable, str(repo / "tools" / "make_scenarios.py"), "--check"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("same") == len(before) == 7
    assert {f: f.stat().st_mtime_ns for f in before} == before
