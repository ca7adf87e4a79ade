"""The Python API checks what it is given as the files do: a Scenario built in Python
(``Scenario(...)``, ``dataclasses.replace``), a Session and a BatchSession built directly."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch.control import make_batch_law
from pter_lab.batch.session import BatchSession
from pter_lab.control import make_law
from pter_lab.errors import InputError
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey
from pter_lab.scenario import Controller, Scenario, Start
from pter_lab.session import Session
from pter_lab.users import UserSpec

REPO = Path(__file__).resolve().parents[1]
SQUARE = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")

BAD = [  # (changes, field named, words of what was expected)
    ({"seed": -1}, "seed", "an integer >= 0"),
    ({"seed": 2.5}, "seed", "an integer"),
    ({"seed": 2**40}, "seed", "<= 4294967295"),
    ({"seed": True}, "seed", "an integer"),
    ({"dt": math.nan}, "dt", "a finite number"),
    ({"dt": 0.0}, "dt", ">= 1e-05"),
    ({"dt": 1.0}, "dt", "<= 0.05"),
    ({"dt": 0.01, "duration": 0.005}, "dt", "a step no longer than the duration"),
    ({"duration": math.inf}, "duration", "a finite number"),
    ({"duration": 1e9}, "duration", "<= 3600"),
    ({"duration": 3000.0, "dt": 1e-5}, "dt", "at most"),
    ({"noise": "xx"}, "noise", "one of: mt19937, philox"),
    ({"name": ""}, "name", "a name with visible text"),
    ({"name": "a\nb"}, "name", ""),
    ({"sensors_ideal": 1}, "sensors_ideal", "True or False"),
    ({"start": Start((math.nan, 1.0))}, "start.theta[0]", "a finite number"),
    ({"start": Start((0.5, 2.0), (math.inf, 0.0))}, "start.omega[0]", "a finite number"),
    ({"start": Start(("0.45", "2.19"))}, "start.theta[0]", "a number"),
    ({"start": Start((0.5, 2.0), (True, False))}, "start.omega[0]", "a number"),
    ({"start": Start((0.5,))}, "start", "two joint angles (rad) and two joint velocities"),
    ({"start": Start((1.0, 1.0))}, "start.theta", "within the joint limits"),
    ({"start": Start((3.0, 5.0))}, "start.theta", "within the joint limits"),
    ({"start": Start((0.5, 2.0), (700.0, 0.0))}, "start.omega[0]", "<= 628.319 (in [-628.319, 628.319] rad/s (a "
     "file's [-36000, 36000] deg/s))"),
    ({"start": (0.5, 2.0)}, "start", "a pter_lab.scenario.Start"),
    ({"hand": HandParams(stiffness=-1.0)}, "hand.stiffness", ">= 0"),
    ({"hand": HandParams(damping=math.nan)}, "hand.damping", "a finite number"),
    ({"hand": HandParams(stiffness=1e6)}, "hand.damping", "damping >= stiffness·dt"),  # the step limit
    ({"script": HandScript((TargetKey(0.0, (0.0, 0.4)), TargetKey(0.0, (0.1, 0.4))))}, "hand.targets[1].t",
     "a time later than the previous key"),
    ({"script": HandScript((TargetKey(0.0, (math.nan, 0.4)),))}, "hand.targets[0].at[0]", "finite"),
    ({"controller": Controller("nope")}, "controller.law", "one of"),
    ({"controller": Controller("impedance", "wrong")}, "controller.translator", "one of"),
    ({"controller": Controller("damping", "cone")}, "controller.translator", "no translator"),
    ({"controller": Controller("impedance", "cone", {"stiffness": -5.0})}, "controller.params.stiffness", ""),
    ({"controller": Controller("impedance", "cone", {"stifness": 5.0})}, "controller.params.stifness", ""),
    ({"user": UserSpec(seed=-3)}, "user.seed", ""),
    ({"device": "default"}, "device", "a pter_lab.physics.device.Device"),
    ({"path": "paths/square.yaml"}, "path", "None or a pter_lab.paths path"),
    ({"source": 3}, "source", "a str"),
    ({"script": HandScript((), (ScriptedForce(0.0, 1.0),))}, "hand.forces[0]", "exactly one of `constant` or"),
    ({"script": HandScript(forces=(ScriptedForce(0.0, 1.0, constant=(1.0, 0.0), push_toward=(0.0, 0.4)),))},
     "hand.forces[0]", "exactly one of `constant` or"),
    ({"user": UserSpec(seed=4), "script": HandScript(), "hand": HandParams(stiffness=-1e9)}, "hand.stiffness",
     ">= 0"),
]


@pytest.mark.parametrize(("changes", "field", "expected"), BAD, ids=[repr(c)[:60] for c, _, _ in BAD])
def test_a_scenario_built_in_python_is_checked_as_its_file_is(changes, field, expected):
    with pytest.raises(InputError) as err:
        replace(SQUARE, **changes)
    text = str(err.value)
    source = changes.get("source", SQUARE.source)
    assert text.startswith(f"Scenario built in Python (from {source}): "), text
    assert f": {field}: found " in text and expected in text, text


def test_a_checked_scenario_stays_what_it_was():
    """Numbers of numpy's types are numbers; a replace of nothing, the law switches and every
    bundled scenario (and one of each built-in device) build again unchanged."""
    same = replace(SQUARE, seed=np.int64(3), dt=np.float64(0.002), duration=np.float32(2.0))
    assert same.seed == 3 and same.dt == 0.002
    for f in sorted((REPO / "scenarios").glob("*.yaml")):
        sc = Scenario.from_yaml(f)
        assert replace(sc) == sc
    # a law without a translator drops the scenario's (it was kept, and a file refuses it)
    assert SQUARE.with_controller("damping").controller.translator is None
    assert SQUARE.with_controller("damping").with_controller("impedance").controller.translator is None
    assert SQUARE.with_controller() is SQUARE


def test_a_follower_scenario_built_in_python_needs_a_path_and_no_script():
    follower = replace(SQUARE, script=HandScript(), user=UserSpec(seed=4))
    assert follower.user.seed == 4
    with pytest.raises(InputError, match=r"user: found .*expected a `path:` for the follower"):
        replace(follower, path=None)
    with pytest.raises(InputError, match=r"either `user:` or `hand.targets`"):
        replace(follower, script=SQUARE.script)


def test_a_session_built_directly_is_checked_and_runs_when_valid():
    dev, path = SQUARE.device, SQUARE.path
    law = make_law("impedance", dev, path, {}, "cone", 0.001)
    s = Session(dev, path, law, seed=3, script=SQUARE.script)
    s.step()
    for kw, field in (({"dt": -0.001}, "dt"), ({"seed": -2}, "seed"), ({"noise": "x"}, "noise"),
                      ({"start": Start((0.5, 0.5))}, "start.theta"), ({"hand": HandParams(max_force=-1.0)},
                      "hand.max_force"), ({"sensors_ideal": "yes"}, "sensors_ideal")):  # fmt: skip
        with pytest.raises(InputError, match=rf"^Session 'session': {re.escape(field)}: found "):
            Session(dev, path, law, **kw)


def test_a_batch_built_directly_names_the_member_whose_input_is_bad():
    dev, path = SQUARE.device, SQUARE.path
    devices, paths = [dev] * 3, [path] * 3
    law = make_batch_law("damping", devices, paths, {}, [None] * 3, 0.001, 3)
    BatchSession(devices, paths, law, seeds=[1, 2, 3]).step()
    with pytest.raises(InputError, match=r"^BatchSession member 2: seed: found 2.5"):
        BatchSession(devices, paths, law, seeds=[1, 2, 2.5])
    with pytest.raises(InputError, match=r"^BatchSession member 1: start.theta: found"):
        BatchSession(devices, paths, law, starts=[None, Start((0.5, 0.5)), None])
    with pytest.raises(InputError, match=r"^BatchSession member 0: dt: found nan"):
        BatchSession(devices, paths, law, dt=math.nan)
    with pytest.raises(ValueError, match="2 seeds for 3 members"):
        BatchSession(devices, paths, law, seeds=[1, 2])


@settings(max_examples=60, deadline=None)
@given(seed=st.one_of(st.integers(-2**33, 2**33), st.integers(0, 2**32 - 1), st.floats()),
       dt=st.one_of(st.floats(), st.floats(1e-5, 0.05)), duration=st.one_of(st.floats(), st.floats(0.0, 60.0)))
def test_a_built_scenario_is_refused_or_is_one_its_file_would_load_as(tmp_path_factory, seed, dt, duration):
    """Any seed, dt and duration: refused with an InputError, or accepted and then the file
    that ``to_dict`` writes loads back to the same values (the file's rules and the built
    scenario's are one)."""
    try:
        sc = replace(SQUARE, seed=seed, dt=dt, duration=duration)
    except InputError as err:
        assert str(err).startswith(f"Scenario built in Python (from {SQUARE.source}): ")
        return
    f = tmp_path_factory.mktemp("api") / "s.yaml"
    sc_dict = sc.to_dict()
    sc_dict["path"] = str(REPO / "paths" / "square.yaml")
    import yaml

    f.write_text(yaml.safe_dump(sc_dict), encoding="utf-8")
    back = Scenario.from_yaml(f)
    assert (back.seed, back.dt, back.duration) == (sc.seed, sc.dt, sc.duration)


def test_a_built_scenario_keeps_its_values_as_read():
    """numpy's numbers become Python's (a Session seeds its noise with the seed, a file is
    written of it); a script of lists is copied into tuples, so changing a list later changes
    nothing the scenario holds, and the next scenario built of it is checked again."""
    sc = replace(SQUARE, seed=np.int64(3), dt=np.float64(0.002), start=Start((np.float64(SQUARE.start.theta[0]),
                                                                                SQUARE.start.theta[1])))  # fmt: skip
    assert type(sc.seed) is int and type(sc.dt) is float and type(sc.start.theta[0]) is float
    Session.from_scenario(sc).step()
    Session(sc.device, sc.path, make_law("free", sc.device, sc.path), seed=np.int64(5)).step()
    import yaml

    assert yaml.safe_load(yaml.safe_dump(sc.to_dict()))["seed"] == 3  # (what save writes)
    at = [0.0, 0.4]
    script = HandScript((TargetKey(0.0, at), TargetKey(1.0, (0.1, 0.4))))
    built = replace(SQUARE, script=script)
    at[0] = math.nan
    assert built.script.targets[0].at == (0.0, 0.4) and isinstance(built.script.targets[0].at, tuple)
    with pytest.raises(InputError, match=r"hand.targets\[0\].at\[0\]: found nan"):
        replace(SQUARE, script=script, seed=1)


def test_a_start_beyond_a_files_angles_is_refused_on_a_device_without_limits():
    free = replace(SQUARE.device, limits=None)
    with pytest.raises(InputError, match=r"start.theta\[0\]: found .*expected a number <= 12.5664"):
        replace(SQUARE, device=free, start=Start((math.radians(5000), math.radians(5090))))


def test_the_law_a_run_switches_to_takes_the_options_and_a_law_without_translator_drops_it(tmp_path, capsys):
    from pter_lab.cli import main

    assert main(["run", str(REPO / "scenarios" / "free_drag.yaml"), "--law", "impedance", "--estimator", "kalman",
                 "--json", str(tmp_path / "m.json")]) == 0  # fmt: skip
    capsys.readouterr()
    s = Session.from_scenario(SQUARE, law="damping", translator="cone")  # the browser's restart passes its dropdown
    assert type(s.law).__name__ == "Damping"
    b = BatchSession.from_scenarios([SQUARE, SQUARE], law="damping", translator="cone")
    assert b.n == 2


def test_a_batch_refuses_a_flag_that_is_not_a_bool_and_lists_of_the_wrong_length():
    dev, path = SQUARE.device, SQUARE.path
    devices, paths = [dev] * 2, [path] * 2
    law = make_batch_law("damping", devices, paths, {}, [None] * 2, 0.001, 2)
    with pytest.raises(InputError, match=r"^BatchSession member 0: sensors_ideal: found 'no', expected True or False"):
        BatchSession(devices, paths, law, sensors_ideal="no")
    assert BatchSession(devices, paths, law, sensors_ideal=[np.True_, False]).sensors_ideal.tolist() == [True, False]
    for key in ("starts", "hands", "scripts"):
        with pytest.raises(ValueError, match=f"1 {key} for 2 members"):
            BatchSession(devices, paths, law, **{key: [None]})


def test_a_follower_given_directly_is_checked_as_a_scenarios_user():
    """`Session(user=Follower(...))` and `BatchSession(users=BatchFollowers(...))` take a
    follower's parameters, seed, correction time and arm by a scenario's `user:` rules."""
    from pter_lab.batch.users import BatchFollowers
    from pter_lab.users import Follower, FollowerParams

    dev, path = SQUARE.device, SQUARE.path
    law = make_law("free", dev, path)
    Session(dev, path, law, user=Follower(FollowerParams(), 3)).step()
    for bad, field in (({"stiffness": 1e6}, "user.params.stiffness"), ({"delay": -0.5}, "user.params.delay"),
                       ({"speed": math.nan}, "user.params.speed"), ({"correction_tau": 1e-4},
                       "user.params.correction_tau")):  # fmt: skip
        with pytest.raises(InputError, match=rf"^Session 'session': {re.escape(field)}: found "):
            Session(dev, path, law, user=Follower(FollowerParams(**bad), 3))
    with pytest.raises(InputError, match=r"user.seed: found -1"):
        Session(dev, path, law, user=_follower_with_seed(-1))
    blaw = make_batch_law("free", [dev] * 2, [path] * 2, {}, [None] * 2, 0.001, 2)
    with pytest.raises(InputError, match=r"^BatchSession member 1: user.params.stiffness: found 1000000"):
        BatchSession([dev] * 2, [path] * 2, blaw, users=BatchFollowers([FollowerParams(), FollowerParams(
            stiffness=1e6)], [0, 1]))  # fmt: skip


def _follower_with_seed(seed):
    from pter_lab.users import Follower, FollowerParams

    f = Follower(FollowerParams(), 0)
    f.seed = seed  # (its constructor takes int(seed) as given)
    return f


def test_names_and_flags_of_a_session_and_a_batch_are_checked_and_kept_as_plain_text():
    dev, path = SQUARE.device, SQUARE.path
    law = make_law("free", dev, path)
    with pytest.raises(InputError, match=r"^Session 'a\\x1bb': name: found 'a\\x1bb'"):
        Session(dev, path, law, name="a\x1bb")

    class Hidden(str):
        def __iter__(self):
            return iter("fine")

    with pytest.raises(InputError, match=r"control or format character U\+001B"):
        replace(SQUARE, name=Hidden("evil\x1b[2J"))
    assert type(replace(SQUARE, name=np.str_("numpy name")).name) is str
    assert type(Session(dev, path, law, noise=np.str_("philox")).noise) is str
    blaw = make_batch_law("free", [dev] * 2, [path] * 2, {}, [None] * 2, 0.001, 2)
    with pytest.raises(ValueError, match="1 names for 2 members"):
        BatchSession([dev] * 2, [path] * 2, blaw, names=["a"])
    with pytest.raises(InputError, match=r"^BatchSession member 1: name: found"):
        BatchSession([dev] * 2, [path] * 2, blaw, names=["a", "\x1b[2J"])
    with pytest.raises(InputError, match=r"^BatchSession: stops: found 'no', expected True or False"):
        BatchSession([dev] * 2, [path] * 2, blaw, stops="no")


def test_a_start_of_numpy_arrays_is_a_start():
    sc = replace(SQUARE, start=Start(np.radians([30.0, 120.0]), np.zeros(2)))
    assert sc.start == Start((math.radians(30.0), math.radians(120.0)), (0.0, 0.0))
    assert all(type(v) is float for v in (*sc.start.theta, *sc.start.omega))


def test_a_replace_keeps_sharing_the_parts_that_were_already_as_read():
    """`replace(sc, seed=i)` a thousand times shares one start, hand, controller and script
    (each member holding its own copies took a batch member ~290 B past the 2 KB aim); a part
    that was not as read (numpy numbers, lists) is replaced by its copy."""
    a = replace(SQUARE, seed=3)
    assert all(getattr(a, k) is getattr(SQUARE, k) for k in ("start", "hand", "controller", "script"))
    b = replace(SQUARE, start=Start((np.float64(SQUARE.start.theta[0]), SQUARE.start.theta[1])))
    assert b.start == SQUARE.start and b.start is not SQUARE.start and type(b.start.theta[0]) is float
    dev, path = SQUARE.device, SQUARE.path
    law = make_batch_law("free", [dev] * 3, [path] * 3, {}, [None] * 3, 0.001, 3)
    batch = BatchSession([dev] * 3, [path] * 3, law, starts=[SQUARE.start] * 3, hands=[SQUARE.hand] * 3)
    assert all(s is SQUARE.start for s in batch.starts) and all(h is SQUARE.hand for h in batch.hands)


def test_trust_in_checked_inputs_is_not_inherited_by_a_thread_or_a_task_started_inside():
    """Inside ``checked_inputs()`` a scenario is built unchecked, in that thread only: an asyncio
    task created inside and run after checks what it builds (with a context variable it took
    the trust along); so does a thread started inside (it did before as well: a thread starts
    in an empty context; pinned, so that no process-wide flag replaces the thread's)."""
    import asyncio
    import threading

    from pter_lab.scenario import checked_inputs

    def build() -> str:
        try:
            replace(SQUARE, seed=-1)
        except InputError as exc:
            return str(exc)
        return "accepted"

    async def later() -> str:
        return build()

    seen: list[str] = []
    loop = asyncio.new_event_loop()
    try:
        with checked_inputs():
            assert build() == "accepted"  # the trust itself (what from_fields relies on)
            thread = threading.Thread(target=lambda: seen.append(build()))
            thread.start()
            thread.join()
            task = loop.create_task(later())
        seen.append(loop.run_until_complete(task))
    finally:
        loop.close()
    assert len(seen) == 2 and all("seed: found -1" in s for s in seen), seen


def test_errors_of_python_calls_do_not_say_command_line():
    """A law switch or a batch law built in Python named "command line" as the source."""
    with pytest.raises(InputError, match=r"^Scenario built in Python \(from .*guided_square.yaml\): law: found "
                                         r"'impedence', expected one of"):
        SQUARE.with_controller("impedence")
    k = np.array([1.0, 2.0, 3.0, -5.0, 1.0])
    with pytest.raises(InputError, match=re.escape("Python call: controller.params.stiffness[3]: found -5.0")):
        make_batch_law("impedance", SQUARE.device, SQUARE.path, {"stiffness": k}, "cone", dt=0.001, n=5)
    with pytest.raises(InputError, match=r"^Python call: controller.law: found 'x'"):
        make_law("x", SQUARE.device, SQUARE.path)
