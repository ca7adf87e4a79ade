"""``pter-lab study export RESULTS_CSV ROW --out scenario.yaml``: one trial as a scenario file.

The scenario names the trial's path file (relative to the new file), its law, translator and
parameters, the follower with its seed and every parameter, the sensor seed, its noise
generator (where it is not the default) and the start pose, so ``pter-lab run`` (and
``pter-lab serve --scenario``) replays the trial exactly: the same metrics as its row.

The results file is read like every input (a regular file of bounded size, streamed; see
:func:`pter_lab.study.outputs.iter_csv`) and the row is checked before anything is written:
every column it needs must be there, and the scenario is written to a temporary file beside
``--out`` and read back exactly as ``pter-lab run`` reads it; only a scenario that loads is
renamed onto ``--out`` (as every output is: :mod:`pter_lab.output_files`). Any bad value is an
:class:`InputError` naming the results file, the row and the column. The device must be built in
(``default``, ``decoupled``) or the one absolute device file every row of the results names,
and a device or path file that does not load is reported without its contents. ``--out``
may not be the results file, a file the results name (a path or device file), a folder or
an existing non-regular file.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from pter_lab.config import MAX_NAME_CHARS, MAX_SEED, Fields, check_string, load_yaml, plain_float, plain_int
from pter_lab.errors import InputError
from pter_lab.output_files import Outputs, check_target, same_file
from pter_lab.physics.device import BUILT_IN_DEVICES, Device
from pter_lab.physics.noise import DEFAULT_NOISE, NOISE_GENERATORS
from pter_lab.study.outputs import iter_csv, read_summary
from pter_lab.study.trials import ID_COLUMNS, PHASES, Trial, digest, freeze
from pter_lab.users import PARAM_NAMES, FollowerParams

OPTIONAL_COLUMNS: tuple[str, ...] = ("noise", "path_digest", "device_digest")
"""Columns read where they are there: results written before them have none (``noise``: the
default generator's; the digests: the files cannot be checked, and the replay is exact only if
they are unchanged)."""
REQUIRED_COLUMNS: tuple[str, ...] = tuple(c for c in ID_COLUMNS if c not in OPTIONAL_COLUMNS) + tuple(
    f"user.{n}" for n in PARAM_NAMES
)
"""The columns an export needs (a results.csv of pter-lab study has them all)."""
HEADER = "# Exported by pter-lab study export: replays one trial of a study exactly.\n"


_ROW_NUMBER = re.compile(r"0|[1-9][0-9]{0,8}")


def _cell(value: str) -> str:
    """A cell as found, quoted (a file name whole; a huge cell cut at 200 characters)."""
    return repr(value) if len(value) <= 200 else repr(value[:200]) + "..."


def _where(row: Any, column: str) -> str:
    return f"row {row}, column {column}"


def _num(row: dict[str, str], key: str, source: str, cast: Any = plain_float) -> Any:
    if key not in row:
        raise InputError(source, key, "no such column", "a results.csv written by pter-lab study")
    try:
        return cast(row[key])
    except (ValueError, OverflowError):
        kind = "an integer" if cast is plain_int else "a number"
        raise InputError(source, _where(row.get("row", "?"), key), _cell(row[key]), kind) from None


def _text(row: dict[str, str], key: str, source: str) -> str:
    """A name column: one line of text without control characters."""
    return check_string(row[key], source, _where(row.get("row", "?"), key), name=True)


def _file_error(exc: InputError, source: str, row: Any, column: str, written: str, what: str) -> InputError:
    """A device or path file that does not load, reported without its contents: its name,
    then where in it and what was expected (never the value found nor an unknown key, which
    could be any line of any file the results name)."""
    if exc.found in ("an unknown key", "an unknown parameter"):  # the field is then the file's own text
        where = " at a key it does not know"
    else:  # a location (line, column) or a key pter-lab reads
        where = f" at {exc.field}" if exc.field else ""
    return InputError(source, _where(row, column), _cell(written),
                      f"{what} that pter-lab loads (this one fails{where}: expected {exc.expected})")  # fmt: skip


def _check_file_name(row: dict[str, str], key: str, source: str, what: str) -> str:
    value = check_string(row[key], source, _where(row.get("row", "?"), key))
    if not value or not os.path.isabs(value):
        raise InputError(source, _where(row.get("row", "?"), key), _cell(value),
                         f"the absolute {what} pter-lab study writes")  # fmt: skip
    return value


def _check_digest(row: dict[str, str], column: str, now: str, source: str, what: str, file: str) -> None:
    """The file a row ran on is unchanged (its contents' digest is the row's), else an
    :class:`InputError`: a replay on a changed file would not be the trial. Where the column is
    there its cell must be filled (an empty one skipped the check)."""
    if row[column] == "":
        raise InputError(source, _where(row.get("row", "?"), column), "an empty cell",
                         f"the digest of the {what} file the study ran on (pter-lab study writes it in every row "
                         f"whose {what} is a file)")  # fmt: skip
    if row[column] != now:
        raise InputError(source, _where(row.get("row", "?"), column), _cell(row[column]),
                         f"the digest of the {what} file {file} as it is now ({now}): it has changed since the "
                         f"study ran; restore the {what} the study ran on, or run the study again")  # fmt: skip


def trial_from_row(row: dict[str, str], source: str) -> Trial:
    """Rebuild the trial of one results row (every value it takes checked; its path file read)."""
    from pter_lab.paths import load_path

    n = row.get("row", "?")
    params = []
    for k, v in row.items():
        if k.startswith("param.") and v != "":
            params.append((k[len("param.") :], _num(row, k, source)))
    unknown = sorted(k for k in row if k.startswith("user.") and k[len("user.") :] not in (*PARAM_NAMES, "model"))
    if unknown:  # as an unknown param.* column is (the law refuses it): a column the trial would not read
        raise InputError(source, unknown[0], "an unknown column",
                         "user.model and user.<parameter> for: " + ", ".join(PARAM_NAMES))  # fmt: skip
    user = FollowerParams(**{p: _num(row, f"user.{p}", source) for p in PARAM_NAMES})
    if row.get("user.model", "follower") != "follower":
        raise InputError(source, _where(n, "user.model"), _cell(row["user.model"]), "follower")
    user_seed = _num(row, "user_seed", source, plain_int)
    if not 0 <= user_seed <= MAX_SEED:
        raise InputError(source, _where(n, "user_seed"), _cell(row["user_seed"]), f"an integer from 0 to {MAX_SEED}")
    sensors = row["sensors"]
    if sensors not in ("ideal", "realistic"):
        raise InputError(source, _where(n, "sensors"), _cell(sensors), "one of: realistic, ideal")
    noise = row.get("noise", DEFAULT_NOISE)
    if noise not in NOISE_GENERATORS:
        raise InputError(source, _where(n, "noise"), _cell(noise), "one of: " + ", ".join(NOISE_GENERATORS))
    device = row["device"]
    if device not in BUILT_IN_DEVICES:
        device = _check_file_name(row, "device", source, "device file")
        if "device_digest" in row:  # (results written before the column have none: unchecked)
            try:  # read once: its digest, and its check as a device (a file that is none is named so first)
                data, read_from = load_yaml(device)
                now = digest(freeze(data))
                Device.from_fields(Fields(data, read_from))
            except InputError as exc:
                raise _file_error(exc, source, n, "device", device, "a device file") from None
            _check_digest(row, "device_digest", now, source, "device", device)
    pfile = _check_file_name(row, "path_file", source, "path file")
    try:
        path = load_path(pfile)
    except InputError as exc:
        raise _file_error(exc, source, n, "path_file", pfile, "a path file") from None
    path_data = freeze(path.to_dict())
    if "path_digest" in row:
        _check_digest(row, "path_digest", digest(path_data), source, "path", pfile)
    if row.get("phase") not in PHASES:
        raise InputError(source, _where(n, "phase"), _cell(row.get("phase", "")), "one of: " + ", ".join(PHASES))
    return Trial(_text(row, "phase", source), _num(row, "user", source, plain_int), user_seed, user, 0, pfile,
                 path_data, _text(row, "condition", source), check_string(row["law"], source,
                 _where(n, "law")), check_string(row["translator"], source, _where(n, "translator")) or None,
                 tuple(params), device, _num(row, "duration", source), _num(row, "dt", source),
                 sensors == "ideal", noise=noise)  # fmt: skip


def _find_row(results: str | Path, row: int) -> tuple[dict[str, str], set[str], set[str]]:
    """The row whose ``row`` column is ``row``, every device and every path file the results name."""
    source = str(results)
    match: dict[str, str] | None = None
    devices: set[str] = set()
    files: set[str] = set()
    n = 0
    for r in iter_csv(results, REQUIRED_COLUMNS):
        n += 1
        if not _ROW_NUMBER.fullmatch(r["row"]):  # (as a study writes it: `+1`, ` 1`, `1.0` are no row's number)
            raise InputError(source, f"data row {n}, column row", _cell(r["row"]), "a row number as a study writes "
                             "it (0, 1, 2, …)")  # fmt: skip
        devices.add(r["device"])
        files.add(r["path_file"])
        if r["row"] == str(row):
            if match is not None:  # an edited file: which trial is meant is not for us to guess
                raise InputError(source, f"row {row}", "two rows numbered so", "one row per number in the `row` column")
            match = r
    if n == 0:
        raise InputError(source, "", "a header but no data rows", "a results.csv with one row per trial")
    if match is None:
        raise InputError("command line", "ROW", row, f"a row number of {results} (0 .. {n - 1})")
    return match, devices, files


def _column(field: str) -> str:
    """The results column a field of the exported scenario comes from."""
    for prefix, column in (("controller.params.", "param."), ("user.params.", "user.")):
        if field.startswith(prefix):
            return column + field[len(prefix) :].split(".")[0].split("[")[0]
    head = field.split("[")[0]
    for prefix, column in (("controller.translator", "translator"), ("controller", "law"), ("user.seed", "user_seed"),
                           ("user", "user.model"), ("start", "path_file"), ("path", "path_file"),
                           ("seed", "sensor_seed"), ("name", "condition")):  # fmt: skip
        if head == prefix or head.startswith(prefix + "."):
            return column
    return head.split(".")[0]


def _validate(tmp: str, row: dict[str, str], source: str, device: str) -> None:
    """Read the written scenario as ``pter-lab run`` does; any error names the results row."""
    from pter_lab.scenario import Scenario

    n = row["row"]
    try:
        Scenario.from_yaml(tmp)
    except InputError as exc:
        if exc.source != tmp:  # an error inside the device or path file the scenario names
            is_device = device not in BUILT_IN_DEVICES and same_file(exc.source, device)
            column = "device" if is_device else "path_file"
            raise _file_error(exc, source, n, column, row[column], "a device file" if is_device else "a path file"
                              ) from None  # fmt: skip
        column = _column(exc.field)
        found = exc.found
        if column in row:  # the cell as written; with what was wrong with it when that is not its value
            found = _cell(row[column]) + (f" ({exc.found})" if exc.found.startswith(("a ", "an ")) else "")
        raise InputError(source, _where(n, column), found, exc.expected) from None


def other_software(summary: dict) -> str | None:
    """What a study's ``summary`` (its ``summary.json``, :func:`read_summary`) says computed its
    rows, when that is not this pter-lab's code: the replay may then differ from the row. None
    when it is the same, or when the summary does not say (none read: ``{}``)."""
    from pter_lab.study.runner import _code_text, code_fingerprint

    try:
        sw = summary["software"]
        theirs = [sw["pter_lab"], sw["code"]]
    except (KeyError, TypeError):  # no summary, or not one that names its software
        return None
    mine = code_fingerprint()
    return None if theirs == list(mine) else f"{_code_text(theirs)}, this is {_code_text(mine)}"


class Exported(NamedTuple):
    """What :func:`export_row` wrote, and what the study's summary says of it."""

    scenario: dict[str, Any]
    """The scenario's mapping, as written."""
    other_software: str | None
    """The code that computed the study's rows when it is not this one (:func:`other_software`)."""


def export_row(results: str | Path, row: int, out: str | Path) -> Exported:
    """Write row ``row`` (the ``row`` column) of ``results`` as a scenario file; returns its
    mapping and what computed the row if not this code (the study's ``summary.json``, read once).

    Raises:
        InputError: a bad results file or row (naming the file, the row and the column), or an
            ``--out`` that is not a file this may write.
    """
    source = str(results)
    out = Path(out)
    inputs = {str(results): f"the results file {results}"}
    check_target("--out", out, inputs)  # before the results are read
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise InputError("command line", "--out", str(out), "a scenario file ending in .yaml or .yml (what `run`, "
                         "`serve --scenario` and `serve --replay` read)")  # fmt: skip
    r, devices, files = _find_row(results, row)
    trial = trial_from_row(r, source)
    device = trial.device_spec
    if len(devices) > 1:
        others = sorted(devices - {device}, key=str)
        raise InputError(source, _where(row, "device"), _cell(device),
                         f"the one device every row of a study names (other rows name {_cell(others[0])})")  # fmt: skip
    for named in sorted(files | ({device} - set(BUILT_IN_DEVICES))):
        what = "device file" if named == device else "path file"
        inputs[named] = f"the {what} {named} (named by {results})"
    folder = Path(results).resolve().parent  # (a link to a results.csv: its study's folder, not the link's)
    summary = read_summary(folder)
    study = summary.get("source_path")
    if isinstance(study, str):  # the study file that wrote these results: a user's, not to be overwritten
        inputs[study] = f"the study file {study[:300]} (named by {folder / 'summary.json'})"
    base = out.absolute().parent.resolve()
    data = trial.scenario_dict(path_spec=os.path.relpath(trial.path_file, base))
    data["seed"] = _num(r, "sensor_seed", source, plain_int)  # the row's own (the path index is not in the file)
    name = f"study trial {row}: user {trial.user}, {trial.condition}, {_text(r, 'path', source)}"
    data["name"] = name if len(name) <= MAX_NAME_CHARS else name[: MAX_NAME_CHARS - 1] + "…"
    if device not in BUILT_IN_DEVICES:
        data["device"] = os.path.relpath(device, base)
    text = HEADER + yaml.safe_dump(data, sort_keys=False)
    with Outputs(inputs) as written:
        tmp = written.reserve("--out", out)
        written.write("--out", lambda f: f.write_text(text, encoding="utf-8"))
        _validate(str(tmp), r, source, device)
        written.commit()
    return Exported(data, other_software(summary))
