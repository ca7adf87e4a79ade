"""Every batched law against its scalar law, member by member and step by step (MJX style).

For each law of ``pter_lab.control.LAWS`` (and each translator of the torque-level laws), on
every bundled path and without a path, N scalar laws with different parameters are driven
through N different random but realistic observation sequences (sensed angles moving through
the workspace, velocities that sometimes sit inside the slip deadband, hand forces, time);
the same observations go to one batched law with per-member parameter arrays. Every field of
``ControlOutput`` is compared by name at every step, and so is the hidden state (the path hint).
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step
from pter_lab.batch.control import BATCH_LAWS, BATCH_TRANSLATORS, VECTORISED, make_batch_law
from pter_lab.batch.control.damping import fit_coefficients as batch_fit
from pter_lab.control import LAWS, ControlOutput, Law, Observation, make_law
from pter_lab.control.damping import fit_coefficients as scalar_fit
from pter_lab.control.translators import TRANSLATORS
from pter_lab.errors import InputError
from pter_lab.paths import load_path
from pter_lab.physics.device import Device

# Both engines do the same float operations in the same order; numpy's transcendental
# functions may differ from the math module's by an ulp, and the damping fit's least squares
# is solved differently (closed form per support vs scipy's NNLS), both ~1e-16 relative.
# 1e-12 relative, with an absolute floor of 1e-12 of the field's largest magnitude (so a
# capacity of 1e-18 vs 0 does not count), bounds that with a wide margin.
_TOLERANCE = 1e-12

PATH_FILES = sorted((Path(__file__).resolve().parents[2] / "paths").glob("*.yaml"))
PATHS = {p.stem: load_path(p) for p in PATH_FILES}
DEVICE = Device.load("default")
DECOUPLED = Device.load("decoupled")

LAW_CASES = [
    (name, tr) for name, cls in LAWS.items() for tr in (sorted(TRANSLATORS) if cls.uses_translator else [None])
]
LAW_IDS = [f"{n}-{t}" if t else n for n, t in LAW_CASES]


def random_params(cls, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Per-member parameters around each declared default, inside its declared range;
    member 0 keeps the defaults."""
    out = {}
    for q in cls.params:
        if q.default > 0.0:
            v = q.default * rng.uniform(0.5, 1.5, n)
        elif q.default == 0.0:
            v = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(q.minimum, q.minimum + 0.2 * (q.maximum - q.minimum), n))
        else:  # a negative default is a "use the file's value" switch: mix it with real values
            v = np.where(rng.random(n) < 0.5, q.default, rng.uniform(0.0, 0.3 * q.maximum, n))
        if q.name in ("brake1", "brake2", "clutch_direct", "clutch_inverting"):
            v = rng.uniform(0.0, 6.0, n)
        if q.step == 1.0 and q.minimum == int(q.minimum) and q.maximum - q.minimum <= 50:  # a choice or a count
            v = rng.integers(int(q.minimum), int(min(q.maximum, q.minimum + 3)) + 1, n).astype(float)
        v = np.clip(v, q.minimum, q.maximum)
        v[0] = q.default
        out[q.name] = v
    return out


class Drive:
    """Random but realistic sensed observations of N members: the arm swinging through the
    workspace around the start pose, velocities with noise (and on some steps inside the
    slip deadband, so the translators see stuck actuators), a hand force, the time."""

    def __init__(self, rng: np.random.Generator, n: int, dt: float = 0.004) -> None:
        start = np.radians([41.8, 138.2])
        self.theta0 = start + rng.normal(0.0, math.radians(12.0), (n, 2))
        self.amp = rng.uniform(math.radians(3.0), math.radians(18.0), (n, 2))
        self.freq = rng.uniform(0.3, 2.0, (n, 2)) * 2.0 * math.pi
        self.phase = rng.uniform(0.0, 2.0 * math.pi, (n, 2))
        self.rng = rng
        self.n = n
        self.dt = dt

    def at(self, k: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        t = k * self.dt
        arg = self.freq * t + self.phase
        theta = self.theta0 + self.amp * np.sin(arg)
        omega = self.amp * self.freq * np.cos(arg) + self.rng.normal(0.0, 0.02, (self.n, 2))
        stuck = self.rng.random(self.n) < 0.2
        omega[stuck] = self.rng.normal(0.0, 0.01, (int(stuck.sum()), 2))
        force = self.rng.normal(0.0, 6.0, (self.n, 2))
        force[self.rng.random(self.n) < 0.1] = 0.0
        return t, theta, omega, force


def assert_output_equal(got, ref: list[ControlOutput], what: str) -> None:
    """Compare a batched output with N scalar outputs, field by field (``ControlOutput._fields``)."""
    n = len(ref)
    for field in ControlOutput._fields:
        r = [getattr(o, field) for o in ref]
        g = getattr(got, field)
        if field == "extra":  # a member whose scalar law gives no such key reads NaN in the batch
            keys = {k for e in r for k in e}
            assert set(g) == keys, f"{what}: extra keys {sorted(g)} != {sorted(keys)}"
            for key in keys:
                want = np.array([e.get(key, np.nan) for e in r], dtype=float)
                # a residual can be pure round-off (~1e-15 of what it is the residual of): floor 1e-12
                _close(np.asarray(g[key]), want, f"{what}: extra[{key}]", floor=1e-12)
            continue
        if field == "motor_torque" and g is None:  # None stands for the scalar (0, 0)
            g = np.zeros((n, 2))
        if r[0] is None:
            assert all(v is None for v in r), f"{what}: {field} None for some members only"
            assert g is None, f"{what}: {field} should be None"
            continue
        assert g is not None, f"{what}: {field} is None"
        if field == "reachable":
            flags, want = np.asarray(g, dtype=bool), np.array(r, dtype=bool)
            np.testing.assert_array_equal(flags, want, err_msg=f"{what}: {field}")
        else:
            _close(np.asarray(g, dtype=float), np.array(r, dtype=float), f"{what}: {field}")


def _close(got: np.ndarray, ref: np.ndarray, what: str, floor: float = 0.0) -> None:
    assert got.shape == ref.shape, f"{what}: shape {got.shape} != {ref.shape}"
    finite = np.isfinite(ref)
    scale = float(np.max(np.abs(ref[finite]))) if finite.any() else 0.0
    atol = max(_TOLERANCE * scale, floor, 1e-300)
    np.testing.assert_allclose(got, ref, rtol=_TOLERANCE, atol=atol, err_msg=what)


def assert_state_equal(batch_law, scalar_laws, what: str) -> None:
    """The hidden state: the path hint of every member (NaN in the batch = None in the scalar)."""
    if not hasattr(batch_law, "frame"):
        return
    ref = np.array([np.nan if law.frame.s is None else law.frame.s for law in scalar_laws])
    got = batch_law.frame.state.s
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref), err_msg=f"{what}: which members have a hint")
    ok = ~np.isnan(ref)
    _close(got[ok], ref[ok], f"{what}: path hint")


def run_both(name, translator, paths, devices, params, drive, steps, *, reset_at=None, reset_mask=None):
    n = len(paths)
    scalar = []
    for i in range(n):
        p = {k: float(v[i]) for k, v in params.items()}
        scalar.append(make_law(name, devices[i], paths[i], p, translator, 0.001))
    one_path = paths[0] if all(p is paths[0] for p in paths) else list(paths)
    one_dev = devices[0] if all(d is devices[0] for d in devices) else list(devices)
    batch = make_batch_law(name, one_dev, one_path, params, translator, 0.001, n)
    for k in range(steps):
        if k == reset_at:
            batch.reset(reset_mask)
            for i in np.flatnonzero(reset_mask):
                scalar[i].reset()
        t, theta, omega, force = drive.at(k)
        ref = [
            law.control(Observation(t, tuple(theta[i]), tuple(omega[i]), tuple(force[i])))
            for i, law in enumerate(scalar)
        ]
        got = batch.control(t, theta, omega, force)
        what = f"{name}/{translator} step {k}"
        assert_output_equal(got, ref, what)
        assert_state_equal(batch, scalar, what)
    return batch


@pytest.mark.parametrize("path_name", [*PATHS, None])
@pytest.mark.parametrize(("name", "translator"), LAW_CASES, ids=LAW_IDS)
def test_law_matches_scalar_member_by_member(name, translator, path_name):
    n = 8
    rng = np.random.default_rng(zlib.crc32(f"{name}/{translator}/{path_name}".encode()))
    path = PATHS[path_name] if path_name else None
    params = random_params(LAWS[name], rng, n)
    steps = 40 if name in VECTORISED else 8  # the loop-of-scalar laws only need their plumbing checked
    run_both(name, translator, [path] * n, [DEVICE] * n, params, Drive(rng, n), steps)


@pytest.mark.parametrize(("name", "translator"), LAW_CASES, ids=LAW_IDS)
def test_mixed_paths_devices_and_reset(name, translator):
    """One batch whose members have different paths (some none), different device models,
    and some of them reset half way (their path hint forgotten, as ``Law.reset`` does)."""
    n = 10
    rng = np.random.default_rng(7)
    names = [*PATHS]
    paths = [None if i % 5 == 4 else PATHS[names[i % len(names)]] for i in range(n)]
    devices = [DEVICE if i % 2 else DECOUPLED for i in range(n)]
    params = random_params(LAWS[name], rng, n)
    mask = np.arange(n) % 3 == 0
    run_both(name, translator, paths, devices, params, Drive(rng, n), 30, reset_at=15, reset_mask=mask)


def test_registry_mirrors_the_scalar_one():
    assert set(BATCH_LAWS) == set(LAWS)
    assert set(VECTORISED) <= set(LAWS)
    assert set(BATCH_TRANSLATORS) == set(TRANSLATORS)
    for name, cls in BATCH_LAWS.items():
        assert cls.scalar is LAWS[name]
        law = make_batch_law(name, DEVICE, PATHS["base_arc"], None, None, 0.001, 3)
        assert law.name == name
        assert law.params == LAWS[name].params
        assert {q.name for q in law.params} == set(law.p) == set(make_law(name, DEVICE, None).p)
        for q in LAWS[name].params:
            np.testing.assert_array_equal(law.p[q.name], np.full(3, q.default))
        assert law.passive == LAWS[name].passive
        assert (law.translator_name == "cone") == LAWS[name].uses_translator


def test_bad_parameters_are_input_errors():
    with pytest.raises(InputError, match=r"controller\.params\.stifness.*unknown parameter"):
        make_batch_law("impedance", DEVICE, None, {"stifness": 1.0}, "cone", 0.001, 2)
    with pytest.raises(InputError, match=r"controller\.params\.stiffness\[1\].*found -5.*>= 0"):
        make_batch_law("impedance", DEVICE, None, {"stiffness": np.array([1.0, -5.0])}, "cone", 0.001, 2)
    with pytest.raises(InputError, match=r"controller\.params\.damping.*2 numbers"):
        make_batch_law("impedance", DEVICE, None, {"damping": [1.0, 2.0, 3.0]}, "cone", 0.001, 2)
    with pytest.raises(InputError, match=r"controller\.law.*one of"):
        make_batch_law("impedence", DEVICE, None, None, None, 0.001, 2)
    with pytest.raises(InputError, match=r"translator"):
        make_batch_law("impedance", DEVICE, None, None, "conе", 0.001, 2)


def test_damping_fit_matches_scalar_nnls():
    """The batched fit (closed form, or the least-squares face of the cone) against the scalar
    fit (closed form, or scipy's NNLS) on random targets, dominant and not."""
    rng = np.random.default_rng(11)
    n = 4000
    c11 = rng.uniform(0.0, 10.0, n)
    c22 = rng.uniform(0.0, 10.0, n)
    c12 = rng.uniform(-15.0, 15.0, n)
    c11[:5] = 0.0
    c12[:3] = 0.0
    c, res = batch_fit(c11, c12, c22)
    ref = [scalar_fit(float(a), float(b), float(d)) for a, b, d in zip(c11, c12, c22, strict=True)]
    np.testing.assert_allclose(c, [r[0] for r in ref], rtol=_TOLERANCE, atol=1e-12 * 15.0)
    np.testing.assert_allclose(res, [r[1] for r in ref], rtol=1e-9, atol=1e-12 * 15.0)
    assert np.all(c >= 0.0)
    dominant = (np.abs(c12) <= c11) & (np.abs(c12) <= c22)
    assert dominant.any() and (~dominant).any()
    np.testing.assert_array_equal(res[dominant], 0.0)


_FINITE = st.floats(-50.0, 50.0, allow_nan=False)


@given(rows=st.lists(st.tuples(*([_FINITE] * 4), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)), min_size=1, max_size=30),
       deadband=st.one_of(st.sampled_from([0.0, 0.3, 1.0]), st.floats(0.0, 2.0)), per_member=st.booleans())
@settings(max_examples=150, deadline=None)
def test_compiled_slip_directions_are_the_numpy_ones(rows, deadband, per_member):
    """Slip directions by the compiled loop equal the numpy ones exactly: sensed slips around
    the deadband (per member or one for all), impending slips of either sign and zero."""
    if not compiled_step.AVAILABLE:
        pytest.skip("numba is not installed (the `fast` and `test` extras have it)")
    arr = np.array(rows)
    n = arr.shape[0]
    theta = np.stack((arr[:, 4], arr[:, 5]), axis=1)
    omega = np.stack((arr[:, 0] * 0.01, arr[:, 1] * 0.01), axis=1)  # slips within a few deadbands
    force = np.stack((arr[:, 2], arr[:, 3]), axis=1)
    omega[::3, 1] = omega[::3, 0]  # a clutch slip of exactly zero
    force[::4] = 0.0  # no impending slip but the centrifugal one
    dev = Device.default()
    from pter_lab.batch.control.common import kinematics, slip_directions
    from pter_lab.batch.device import BatchDevice

    bd = BatchDevice.from_devices([dev] * n, 0.001)
    kin = kinematics(bd, theta, omega, force)
    db = np.linspace(0.0, 2.0 * deadband, n) if per_member else deadband
    got = {}
    for on in (False, True):
        was = compiled_step.set_enabled(on)
        try:
            got[on] = slip_directions(omega, kin, db)
        finally:
            compiled_step.set_enabled(was)
    np.testing.assert_array_equal(got[False], got[True])


def test_compiled_damping_fit_is_the_numpy_fit_to_the_bit():
    """The compiled fit (a loop over members) gives the numpy fit's numbers exactly, on random
    targets dominant and not, zeros, ties and non-finite entries."""
    if not compiled_step.AVAILABLE:
        pytest.skip("numba is not installed (the `fast` and `test` extras have it)")
    rng = np.random.default_rng(12)
    n = 20000
    c11, c22 = rng.uniform(-1.0, 10.0, n), rng.uniform(-1.0, 10.0, n)
    c12 = rng.uniform(-15.0, 15.0, n) * 10.0 ** rng.uniform(-8, 2, n)
    c11[:6], c12[3:9], c22[6:12] = 0.0, 0.0, 0.0
    c12[12:20] = c11[12:20] * np.array([1, -1, 1, -1, 1, -1, 1, -1])  # |C12| = C11: the dominance edge
    c11[20], c12[21], c22[22], c12[23] = np.nan, np.nan, np.inf, -np.inf
    got = {}
    for on in (False, True):
        was = compiled_step.set_enabled(on)
        try:
            with np.errstate(invalid="ignore"):  # the non-finite targets
                got[on] = batch_fit(c11, c12, c22)
        finally:
            compiled_step.set_enabled(was)
    for a, b in zip(got[False], got[True], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.skipif(not hasattr(Law, "step"), reason="the scalar laws have no estimator/lag-compensation step")
@pytest.mark.parametrize(("name", "translator"), [c for c in LAW_CASES if c[1] in (None, "cone")], ids=str)
def test_step_matches_scalar_step(name, translator):
    """``step`` (estimator, law, lag compensation, coil model) member by member against the
    scalar ``Law.step``, members with the options on and off mixed, and a time that jumps back
    (a session reset) half way; the coil model is hidden state and compared too."""
    n = 6
    rng = np.random.default_rng(zlib.crc32(f"step/{name}/{translator}".encode()))
    params = random_params(LAWS[name], rng, n)
    scalar = [
        make_law(name, DEVICE, PATHS["s_curve"], {k: float(v[i]) for k, v in params.items()}, translator, 0.001)
        for i in range(n)
    ]
    batch = make_batch_law(name, DEVICE, PATHS["s_curve"], params, translator, 0.001, n)
    drive = Drive(rng, n, dt=0.001)
    for k in [*range(12), *range(6)]:
        t, theta, omega, force = drive.at(k)
        ref = [
            law.step(Observation(t, tuple(theta[i]), tuple(omega[i]), tuple(force[i]))) for i, law in enumerate(scalar)
        ]
        got = batch.step(t, theta, omega, force)
        assert_output_equal(got, ref, f"{name}/{translator} step() at t = {t}")
        if hasattr(batch, "coil_model") and not hasattr(batch, "members"):
            _close(batch.coil_model, np.array([law.coil_model for law in scalar]), f"{name}: coil model")


def edge_observations(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observations at the edges of the laws' arithmetic: links aligned (det J = 0, the
    Tikhonov branch of the 2×2 solve) or nearly, exactly at rest (the impending-slip branch),
    no hand force (nothing impending: d = 0), velocities exactly at the deadband."""
    rng = np.random.default_rng(3)
    th1 = rng.uniform(0.2, 1.4, n)
    elbow = rng.choice([0.0, np.pi, 1e-10, np.pi - 1e-12, 0.5, 1.7], n)
    theta = np.stack([th1, th1 + elbow], axis=1)
    omega = rng.choice([0.0, 0.3, -0.3, 1.0], (n, 2)) * rng.choice([0.0, 1.0], (n, 1))
    force = rng.normal(0.0, 5.0, (n, 2)) * rng.choice([0.0, 1.0], (n, 1))
    return theta, omega, force


@pytest.mark.parametrize(("name", "translator"), LAW_CASES, ids=LAW_IDS)
def test_edge_observations_match_scalar(name, translator):
    n = 24
    rng = np.random.default_rng(zlib.crc32(f"edge/{name}/{translator}".encode()))
    for path in (PATHS["straight_line"], PATHS["s_curve"], None):
        params = random_params(LAWS[name], rng, n)
        theta, omega, force = edge_observations(n)
        scalar = [make_law(name, DEVICE, path, {k: float(v[i]) for k, v in params.items()}, translator, 0.001)
                  for i in range(n)]  # fmt: skip
        batch = make_batch_law(name, DEVICE, path, params, translator, 0.001, n)
        ref = [
            law.control(Observation(0.0, tuple(theta[i]), tuple(omega[i]), tuple(force[i])))
            for i, law in enumerate(scalar)
        ]
        assert_output_equal(batch.control(0.0, theta, omega, force), ref, f"{name}/{translator} edge, {path}")
