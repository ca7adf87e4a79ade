"""``run_study``: a study file in, an output folder of results and statistics out."""

from __future__ import annotations

import os
import time
from pathlib import Path

from pter_lab.errors import InputError
from pter_lab.output_files import Outputs, check_target, entry_kind
from pter_lab.study import outputs, stats
from pter_lab.study.runner import ChunkStore, Executor, make_trials, run_trials
from pter_lab.study.spec import METRICS, StudySpec

OUTPUT_FILES: tuple[str, ...] = ("results.csv", "summary.json", "report.md", *outputs.FIGURES)
"""The files a study writes into its output folder (besides ``chunks/``)."""


def inputs_of(spec: StudySpec) -> dict[str, str]:
    """The files a study reads (its file, its path files, a device file): no output may be one."""
    inputs = {spec.source: f"the study file {spec.source}"}
    inputs.update({p: f"the path file {p} (of the study)" for p in spec.paths})
    if spec.device_data is not None:
        inputs[spec.device_spec] = f"the device file {spec.device_spec} (of the study)"
    return inputs


def check_outputs(out: Path, inputs: dict[str, str] | None = None) -> None:
    """Before any work: ``out`` is a folder or absent, and each of :data:`OUTPUT_FILES` in it
    absent or a writable regular file and none of ``inputs`` (file → what it is), even through
    a link (else an :class:`InputError` naming it; nothing is moved or removed)."""
    kind = entry_kind(out)
    if kind not in ("nothing", "a folder"):
        raise InputError("command line", "--out", f"{out} ({'a file' if kind == 'file' else kind})",
                         "a folder for the study's outputs")  # fmt: skip
    for name in OUTPUT_FILES if kind == "a folder" else ():
        check_target("--out", out / name, inputs or {})


def _sort_rows(rows: list[dict], cond_order: dict[str, int]) -> list[dict]:
    rows = sorted(rows, key=lambda r: (r["phase"] != "main", r["user"], r["_pi"], cond_order[r["condition"]]))
    for i, r in enumerate(rows):
        r.pop("_pi", None)
        r["row"] = i
    return rows


def run_study(spec: StudySpec, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, engine: str = "scalar") -> dict:  # fmt: skip
    """Run (or resume) a study; writes the outputs into ``out`` and returns the summary."""
    out = Path(out)
    inputs = inputs_of(spec)
    check_outputs(out, inputs)
    store = ChunkStore(out, verify=True)
    t0 = time.perf_counter()
    try:
        executor = Executor(workers, scheduler, engine)
    except BaseException:  # no cluster to run on: leave no empty output folder behind
        store.remove_if_unused()
        raise
    timing: dict = {"where": executor.where, "engine": engine, "phases": {}}
    try:
        train_rows: list[dict] = []
        sweep_info = None
        conditions = list(spec.conditions)
        users = range(spec.n_train, spec.users)
        if spec.sweep is not None:
            sw = spec.sweep
            trials = make_trials(spec, "train", sw.candidates, range(spec.n_train))
            train_rows, timing["phases"]["train"] = run_trials(trials, store, executor, spec.chunk, "sweep (training)",
                                                               progress)  # fmt: skip
            col, scale, _ = METRICS[sw.objective]
            vals = stats.per_user(train_rows, col, scale)
            means = {c.name: sum(vals[c.name].values()) / len(vals[c.name]) for c in sw.candidates if vals.get(c.name)}
            best = min(sw.candidates, key=lambda c: means.get(c.name, float("inf")))
            sweep_info = {"law": sw.law, "translator": sw.translator, "objective": sw.objective,
                          "training_users": list(range(spec.n_train)), "training_means": means, "best": best.name,
                          "best_params": best.params_dict()}  # fmt: skip
            conditions.append(best)
        trials = make_trials(spec, "main", conditions, users)
        main_rows, timing["phases"]["main"] = run_trials(trials, store, executor, spec.chunk, "study", progress)
    finally:
        executor.close()
    pidx = {p: i for i, p in enumerate(spec.paths)}
    order = {c.name: i for i, c in enumerate(conditions)}
    order.update({c.name: len(order) + i for i, c in enumerate(spec.sweep.candidates if spec.sweep else ())
                  if c.name not in order})  # fmt: skip
    for r in train_rows + main_rows:
        r["_pi"] = pidx[r["path_file"]]
    rows = _sort_rows(train_rows + main_rows, order)
    main = [r for r in rows if r["phase"] == "main"]
    names = [c.name for c in conditions]
    per_path = outputs.per_path_metrics(main, spec.paths, names, spec.baseline)  # keyed by outputs.path_keys
    metrics = {}
    for m, (col, scale, label) in METRICS.items():
        entry = {"label": label, "overall": stats.compare(stats.per_user(main, col, scale), names, spec.baseline)}
        entry["per_path"] = per_path[m]
        metrics[m] = entry
    ph = timing["phases"]
    timing["wall_s"] = time.perf_counter() - t0
    timing["trials_run"] = sum(v["trials_run"] for v in ph.values())
    timing["chunks_reused"] = sum(v["chunks_reused"] for v in ph.values())
    run_s = sum(v["wall_s"] for v in ph.values())
    steps = sum(v["session_steps"] for v in ph.values())
    timing["session_steps_per_s"] = steps / run_s if run_s > 0 and steps else None
    summary = {
        "name": spec.name, "source": spec.source, "source_path": os.path.realpath(spec.source),
        "users": spec.users, "n_train": spec.n_train,
        "users_reported": spec.users - spec.n_train, "seed": spec.seed,
        "paths": outputs.path_keys(spec.paths), "path_files": list(spec.paths),
        "duration": spec.duration, "dt": spec.dt, "sensors": "ideal" if spec.sensors_ideal else "realistic",
        "noise": spec.noise,
        "conditions": [{"name": c.name, "law": c.law, "translator": c.translator, "params": c.params_dict()}
                       for c in conditions],
        "baseline": spec.baseline, "sweep": sweep_info, "n_resamples": stats.N_RESAMPLES,
        "metrics": metrics, "timing": timing,
        "population": {k: list(v) for k, v in spec.population.ranges.items()},
        "software": software(),
    }  # fmt: skip
    # every output at once, renamed into place only when all are written (an interrupted or
    # failed write leaves the previous run's outputs whole)
    figures: list[str] = []
    with Outputs(inputs) as written:
        tmp = {name: written.reserve("--out", out / name, key=name) for name in OUTPUT_FILES}
        written.write("results.csv", lambda f: outputs.write_csv(rows, f))
        written.write("summary.json", lambda f: outputs.write_json(summary, f))
        written.write("report.md", lambda f: f.write_text(outputs.report_markdown(summary), encoding="utf-8"))
        # both figures under one key (an OSError is named by --out as any output's)
        written.write("ci.png", lambda _: figures.extend(outputs.write_figures(summary, tmp)))
        for name in set(outputs.FIGURES) - set(figures):  # no matplotlib: nothing to rename into place
            written.release(name)
        written.commit()
    summary["figures"] = figures
    # an earlier run's figures would sit beside this report showing other results: removed, and said
    summary["figures_removed"] = [name for name in outputs.FIGURES if name not in figures and _remove_file(out / name)]
    return summary


def _remove_file(f: Path) -> bool:
    """Remove ``f`` if it is a regular file (not a link, a folder); whether it was removed."""
    if entry_kind(f) != "file":
        return False
    try:
        f.unlink()
    except OSError:
        return False
    return True


def software() -> dict[str, str | None]:
    """What computed the rows: pter-lab's version and :func:`~pter_lab.study.runner.code_fingerprint`
    (the chunk files record it too), and the versions of the libraries whose arithmetic they
    depend on (numpy's vector loops differ between builds at round-off; numba compiles the
    batch kernels)."""
    import importlib.metadata
    import platform

    from pter_lab.study.runner import code_fingerprint

    version, code = code_fingerprint()
    out: dict[str, str | None] = {"pter_lab": version, "code": code, "python": platform.python_version()}
    for lib in ("numpy", "scipy", "numba"):
        try:
            out[lib] = importlib.metadata.version(lib)
        except importlib.metadata.PackageNotFoundError:
            out[lib] = None
    return out
