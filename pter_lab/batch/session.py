"""The batched simulation loop: :class:`BatchSession` steps N sessions at once.

Interface (N is the batch size; every array has the batch axis first):

- The law is a batched law of :mod:`pter_lab.batch.control` (``make_batch_law``): ``name``,
  ``translator_of(i)`` (member i's translator name), ``reset()`` and ``step(t, theta (N, 2),
  omega (N, 2), force (N, 2))`` (estimator, law, lag compensation: the scalar ``Law.step``; ``control`` if it has no
  ``step``) on the *sensed* angles (rad), velocities (rad/s) and tip force (N), returning a
  ``BatchControlOutput``: ``capacities (N, 4)`` (N·m), ``tau_desired (N, 2) | None``,
  ``reachable (N,) | None``, ``motor_torque (N, 2) | None`` (None: zero), ``extra``.
- The path tracker projects through :func:`pter_lab.batch.paths.batch_path`:
  ``nearest(x (N,), y (N,), hint_s (N,), nan = no hint)`` and ``arc_delta(s0, s1)``, the
  scalar ``Path.nearest`` / ``Path.arc_delta`` per member; members are grouped by path.
- :class:`BatchSession` has the scalar ``Session``'s ``reset()`` / ``step()`` / ``run(steps)``
  and ``metrics(i)``, which *is* ``Session.metrics`` run on member i's books.

The loop per step is the scalar ``Session.step``: hand force → sense → control → coils,
friction and physics → ledger → path tracker.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any, NamedTuple

import numpy as np

from pter_lab.batch import compiled_step, dynamics, path_table
from pter_lab.batch.control import make_batch_law
from pter_lab.batch.device import BatchDevice, handle_motion
from pter_lab.batch.dynamics import BatchStepInfo
from pter_lab.batch.hand import BatchHand
from pter_lab.batch.ledger import BatchLedger
from pter_lab.batch.pymath import hypot_array
from pter_lab.batch.sensors import BatchSensors
from pter_lab.batch.users import BatchFollowers
from pter_lab.config import show
from pter_lab.errors import InputError
from pter_lab.paths.base import BRANCH_JUMP
from pter_lab.physics.device import Device
from pter_lab.physics.hand import HandParams, HandScript
from pter_lab.physics.ledger import EnergyLedger
from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.scenario import Scenario, Start, check_session_inputs, checked_inputs


class BatchReading(NamedTuple):
    """What the members' sensors read at the start of a step (each (N,))."""

    theta1: np.ndarray
    theta2: np.ndarray
    omega1: np.ndarray
    omega2: np.ndarray
    fx: np.ndarray
    fy: np.ndarray


class BatchTracker:
    """Path-error, progress and torque-tracking statistics of N members (the scalar ``Tracker``).

    Members are grouped by their path object; each group is projected at once through the
    batched path (``pter_lab.batch.paths.batch_path``). Members without a path keep n = 0.
    """

    def __init__(self, paths: Sequence[Any]) -> None:
        n = len(paths)
        self.n = np.zeros(n, dtype=np.int64)
        self.err_sq = np.zeros(n)
        self.err_max = np.zeros(n)
        self.progress = np.zeros(n)
        self.hint = np.full(n, np.nan)
        """(N,) arc length of the last nearest point (nan: none yet)."""
        self.last = np.zeros((n, 6))
        """(N, 6) the last nearest point, its unit tangent and the handle (m): x, y, tx, ty, hx, hy."""
        self.torque_n = np.zeros(n, dtype=np.int64)
        self.torque_sq = np.zeros(n)
        self.torque_exact = np.zeros(n, dtype=np.int64)
        self.fit_n = np.zeros(n, dtype=np.int64)
        self.fit_sq = np.zeros(n)
        self.fit_max = np.zeros(n)
        self.region_n = np.zeros(n, dtype=np.int64)
        self.region_found = np.zeros(n, dtype=np.int64)
        self.groups: list[tuple[Any, np.ndarray]] = []
        by_id: dict[int, list[int]] = {}
        keep: dict[int, Any] = {}
        for i, p in enumerate(paths):
            if p is not None:
                by_id.setdefault(id(p), []).append(i)
                keep[id(p)] = p
        if by_id:
            from pter_lab.batch.paths import batch_path

            for key, members in by_id.items():
                idx = np.array(members)
                self.groups.append((batch_path(keep[key]), None if len(idx) == n else idx))
        self.table = path_table.table(paths) if by_id else None
        """Compiled per-member path queries (None: the numpy groups above)."""

    def path(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Book the handle positions (N,) after a step; returns the path errors (N,) (nan: no path)."""
        if self.table is not None and compiled_step.enabled():
            tb = self.table
            err = np.empty(len(x))
            path_table.track(tb.shape, tb.segs, tb.verts, tb.row, np.ascontiguousarray(x, dtype=float),
                             np.ascontiguousarray(y, dtype=float), self.hint, self.last, self.progress, self.n,
                             self.err_sq, self.err_max, err)  # fmt: skip
            return err
        err = np.full(len(x), np.nan)
        for bp, idx in self.groups:
            if idx is None:
                hint = self.hint
                near = bp.nearest(x, y, hint)
                self.progress += self._steps(bp, hint, self.last, near, x, y)
                self.hint = near.s.copy()
                self.last = np.column_stack((near.point, near.tangent, x, y))
                d = near.distance
                err = d
                self.n += 1
                self.err_sq += d * d
                np.maximum(self.err_max, d, out=self.err_max)
            else:
                hint = self.hint[idx]
                xi, yi = x[idx], y[idx]
                near = bp.nearest(xi, yi, hint)
                self.progress[idx] += self._steps(bp, hint, self.last[idx], near, xi, yi)
                self.hint[idx] = near.s
                self.last[idx] = np.column_stack((near.point, near.tangent, xi, yi))
                d = near.distance
                err[idx] = d
                self.n[idx] += 1
                self.err_sq[idx] += d * d
                self.err_max[idx] = np.maximum(self.err_max[idx], d)
        return err

    @staticmethod
    def _steps(bp: Any, hint: np.ndarray, last: np.ndarray, near: Any, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Each member's progress in this step (m): the scalar ``progress_step`` on arrays (0
        where there was no nearest point before)."""
        had = ~np.isnan(hint)
        arc = bp.arc_delta(np.where(had, hint, 0.0), near.s)
        chord = hypot_array(near.point[:, 0] - last[:, 0], near.point[:, 1] - last[:, 1])
        along = last[:, 2] * (x - last[:, 4]) + last[:, 3] * (y - last[:, 5])
        return np.where(had, np.where(np.abs(arc) > BRANCH_JUMP * chord, along, arc), 0.0)

    def torque(self, out: Any, info: BatchStepInfo) -> None:
        """Book the law's diagnostics (fit residual, region found) and its torque tracking."""
        extra = getattr(out, "extra", None)
        if extra:
            r = extra.get("fit_residual")
            if r is not None:
                self.fit_n += 1
                self.fit_sq += r * r
                np.maximum(self.fit_max, r, out=self.fit_max)
            f = extra.get("region_found")
            if f is not None:  # NaN: a member whose translator has no region (a mixed batch)
                f = np.asarray(f)
                self.region_n += ~np.isnan(f)
                self.region_found += f >= 0.5
        if out.tau_desired is None:
            return
        t = info.torque
        td = out.tau_desired
        mt = out.motor_torque
        m1 = 0.0 if mt is None else mt[:, 0]
        m2 = 0.0 if mt is None else mt[:, 1]
        e1 = t[:, 0] + t[:, 2] + t[:, 3] + m1 - td[:, 0]
        e2 = t[:, 1] - t[:, 2] + t[:, 3] + m2 - td[:, 1]
        self.torque_n += 1
        self.torque_sq += e1 * e1 + e2 * e2
        if out.reachable is not None:
            self.torque_exact += np.asarray(out.reachable, dtype=bool)

    def nbytes(self) -> int:
        own = sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))
        return own + (0 if self.table is None else self.table.nbytes())


class BatchSession:
    """N simulated P-TERs under one (batched) law, each with its own device, path, hand,
    script, sensors seed and start; the scalar :class:`pter_lab.session.Session` member by member.

    Args:
        devices: N devices.
        paths: N paths (None: no path).
        law: the batched law (see the module docstring), built for these N members.
        dt: control and physics step (s), one for all members.
        hands: N hand couplings (None: defaults).
        scripts: N scripts (None: empty).
        sensors_ideal: one flag, or N flags.
        seeds: N sensor-noise seeds.
        noise: one sensor-noise generator (``mt19937`` or ``philox``) or N; None: the default for all.
        starts: N initial poses (None: the scalar default, handle at (0, 0.40)).
        stops: joint stops active.
        names: N scenario names (for ``metrics``).
        users: simulated users whose forces replace the hands' (an object with
            ``reset(paths, dt, x (N,), y (N,))`` and ``force(t, x, y, xd, yd) -> (fx, fy)``,
            e.g. :class:`pter_lab.batch.users.BatchFollowers`); None: the hands and scripts.
    """

    def __init__(
        self,
        devices: Sequence[Device],
        paths: Sequence[Any],
        law: Any,
        *,
        dt: float = 0.001,
        hands: Sequence[HandParams | None] | None = None,
        scripts: Sequence[HandScript | None] | None = None,
        sensors_ideal: bool | Sequence[bool] = False,
        seeds: Sequence[int] | None = None,
        noise: str | Sequence[str] | None = None,
        starts: Sequence[Start | None] | None = None,
        stops: bool = True,
        names: Sequence[str] | None = None,
        users: Any = None,
    ) -> None:
        n = len(devices)
        if len(paths) != n:
            raise ValueError(f"{len(paths)} paths for {n} devices")
        self.n = n
        self.devices = tuple(devices)
        self.paths = tuple(paths)
        self.law = law
        one = not isinstance(sensors_ideal, (list, tuple, np.ndarray))  # one flag for all, or N

        def each(values: Any, default: Any) -> Any:
            return values if values is not None else [default] * n

        per = {
            "hands": each(hands, None), "scripts": each(scripts, None), "starts": each(starts, None),
            "seeds": each(seeds, 0), "noise": (noise,) * n if isinstance(noise, str) else each(noise, DEFAULT_NOISE),
            "sensors_ideal": [sensors_ideal] * n if one else sensors_ideal, "names": each(names, "session"),
        }  # fmt: skip
        for key, values in per.items():
            if len(values) != n:
                raise ValueError(f"{len(values)} {key} for {n} members")
        if not isinstance(stops, (bool, np.bool_)):
            raise InputError("BatchSession", "stops", show(stops), "True or False")
        followers = users if isinstance(users, BatchFollowers) else None
        if followers is not None and followers.n != n:
            raise ValueError(f"{followers.n} followers for {n} members")
        members = []
        for i, d in enumerate(self.devices):  # each member as a scalar Session checks its inputs
            members.append(check_session_inputs(
                f"BatchSession member {i}", d, name=per["names"][i], dt=dt, seed=per["seeds"][i],
                noise=per["noise"][i], sensors_ideal=per["sensors_ideal"][i], start=per["starts"][i],
                hand=per["hands"][i], script=per["scripts"][i],
                follower=None if followers is None else (followers.params[i], followers.seeds[i])))  # fmt: skip
        read = [tuple(column) for column in zip(*members)] or [()] * 8
        names_read, dts, seeds_read, noise_read, ideal_read, starts_read, hands_read, scripts_read = read
        self.dt = dts[0] if n else dt  # as read (one dt for all)
        self.hands, self.scripts, self.starts, self.names = hands_read, scripts_read, starts_read, names_read
        self.sensors_ideal = np.array(ideal_read, dtype=bool)
        self.seeds = tuple(int(s) for s in seeds_read)
        self.noise = None if set(noise_read) <= {DEFAULT_NOISE} else tuple(noise_read)
        """The members' sensor-noise generators (None: the default for all)."""
        self.stops = bool(stops)
        self.device = BatchDevice.from_devices(self.devices, self.dt, reuse=getattr(law, "device_stack", None))
        self.hand = BatchHand(self.hands, self.scripts)
        self.users = users
        self.reset()

    @classmethod
    def from_scenarios(
        cls,
        scenarios: Sequence[Scenario],
        *,
        law: str | None = None,
        translator: str | None = None,
        params: dict[str, Any] | None = None,
    ) -> BatchSession:
        """One member per scenario (all with one dt and, after the overrides, one law; the
        translators may differ: each member translates with its own).

        ``params`` overrides the scenarios' law parameters: ``{name: number or N numbers}``.
        """
        from pter_lab.control import law_class

        scs = [sc.with_controller(law, translator) for sc in scenarios]
        laws = {sc.controller.law for sc in scs}
        if len(laws) != 1:
            raise ValueError(f"one law per batch, got {sorted(laws)}")
        dts = {sc.dt for sc in scs}
        if len(dts) != 1:
            raise ValueError(f"one dt per batch, got {sorted(dts)}")
        name, dt = laws.pop(), dts.pop()
        if params is None:
            keys = sorted({k for sc in scs for k in sc.controller.params})
            params = {}
            for k in keys:
                default = next(q.default for q in law_class(name).params if q.name == k)
                params[k] = np.array([sc.controller.params.get(k, default) for sc in scs], dtype=float)
        devices = [sc.device for sc in scs]
        paths = [sc.path for sc in scs]
        translators = [sc.controller.translator for sc in scs]  # make_batch_law's default for None
        lw = make_batch_law(name, devices, paths, params, translators, dt, len(scs), source=scs[0].source)
        with checked_inputs():  # each Scenario's values are checked when it is built
            return cls(devices, paths, lw, dt=dt, hands=[sc.hand for sc in scs], scripts=[sc.script for sc in scs],
                       sensors_ideal=[sc.sensors_ideal for sc in scs], seeds=[sc.seed for sc in scs],
                       noise=[sc.noise for sc in scs], starts=[sc.start for sc in scs],
                       names=[sc.name for sc in scs], users=_users(scs))  # fmt: skip

    # -- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Every member back to its start pose, books cleared, time 0 (law state cleared)."""
        n = self.n
        self.theta1 = np.array([s.theta[0] for s in self.starts], dtype=float)
        self.theta2 = np.array([s.theta[1] for s in self.starts], dtype=float)
        self.omega1 = np.array([s.omega[0] for s in self.starts], dtype=float)
        self.omega2 = np.array([s.omega[1] for s in self.starts], dtype=float)
        self.coil = np.zeros((n, 4))
        self.k = 0
        self.sensors = BatchSensors(
            [d.sensors for d in self.devices], self.dt, ideal=bool(self.sensors_ideal.all()), seeds=self.seeds,
            noise=self.noise,
        )
        self.sensors.reset(self.omega1, self.omega2)
        ke = np.array([d.kinetic_energy(*s.theta, *s.omega) for d, s in zip(self.devices, self.starts)])
        self.ledger = BatchLedger(ke)
        self.tracker = BatchTracker(self.paths)
        self.law.reset()
        # the scalar loop calls Law.step (estimator, law, lag compensation); a batched law
        # without one is its control
        self._law_step = getattr(self.law, "step", None) or self.law.control
        self.info: BatchStepInfo | None = None
        self.out: Any = None
        self.reading: BatchReading | None = None
        self.hand_force = (np.zeros(n), np.zeros(n))
        self.path_error = np.full(n, np.nan)
        if self.users is not None:
            self.users.reset(self.paths, self.dt, *self.device.handle(self.theta1, self.theta2))

    @property
    def t(self) -> float:
        return self.k * self.dt

    @property
    def theta(self) -> np.ndarray:
        """(N, 2) joint angles (rad)."""
        return np.stack((self.theta1, self.theta2), axis=1)

    @property
    def omega(self) -> np.ndarray:
        """(N, 2) joint velocities (rad/s)."""
        return np.stack((self.omega1, self.omega2), axis=1)

    # -- the loop ---------------------------------------------------------------------------
    def step(self) -> None:
        """One control and physics step of every member."""
        dev = self.device
        t = self.k * self.dt
        th1, th2, w1, w2 = self.theta1, self.theta2, self.omega1, self.omega2
        x, y, xd, yd = handle_motion(dev.l1, dev.l2, th1, th2, w1, w2)
        if self.users is not None:  # simulated users move the handles
            fx, fy = self.users.force(t, x, y, xd, yd)
        else:
            fx, fy = self.hand.force(t, x, y, xd, yd)
        r = BatchReading(*self.sensors.read(th1, th2, w1, w2, fx, fy))
        if not self.sensors.ideal and self.sensors_ideal.any():
            ideal = self.sensors_ideal
            r = BatchReading(*(np.where(ideal, a, b) for a, b in zip((th1, th2, w1, w2, fx, fy), r)))
        out = self._law_step(
            t, np.stack((r.theta1, r.theta2), axis=1), np.stack((r.omega1, r.omega2), axis=1),
            np.stack((r.fx, r.fy), axis=1),
        )  # fmt: skip
        if getattr(self.law, "passive", True) and out.motor_torque is not None:
            out = out._replace(motor_torque=None)  # a passive law drives no motor, whatever it returns
        (th1, th2, w1, w2, self.coil), info = dynamics.step(
            dev, th1, th2, w1, w2, self.coil, out.capacities, fx, fy, self.dt,
            motor_torque=out.motor_torque, stops=self.stops,
        )  # fmt: skip
        self.theta1, self.theta2, self.omega1, self.omega2 = th1, th2, w1, w2
        self.ledger.add(info)
        self.path_error = self.tracker.path(*dev.handle(th1, th2))
        self.tracker.torque(out, info)
        self.k += 1
        self.info, self.out, self.reading, self.hand_force = info, out, r, (fx, fy)

    def run(self, steps: int) -> None:
        """Advance every member ``steps`` steps."""
        for _ in range(steps):
            self.step()

    # -- results ----------------------------------------------------------------------------
    def metrics(self, i: int, *, scenario: str | None = None, wall_time: float = 0.0) -> dict:
        """Member i's metrics: the scalar ``Session.metrics`` itself, run on member i's books.

        The member's tracker and ledger are copied into the scalar ``Tracker`` and
        ``EnergyLedger`` (every field the scalar declares; a field the batch does not keep is
        an error, not a silent default), so the dictionary is the scalar's by construction.
        """
        from types import SimpleNamespace

        from pter_lab.physics.dynamics import State
        from pter_lab.session import Session, Tracker

        tracker = Tracker()
        for key in vars(tracker):
            if key.startswith("_"):
                continue
            tracker.__dict__[key] = _item(getattr(self.tracker, key), i)
        ledger = EnergyLedger()
        for f in fields(EnergyLedger):
            setattr(ledger, f.name, _item(getattr(self.ledger, f.name), i))
        th = (float(self.theta1[i]), float(self.theta2[i]))
        om = (float(self.omega1[i]), float(self.omega2[i]))
        tr_name = self.law.translator_of(i)
        view = SimpleNamespace(
            tracker=tracker,
            ledger=ledger,
            state=State(th, om, tuple(float(c) for c in self.coil[i]), self.k * self.dt),
            path=self.paths[i],
            law=SimpleNamespace(name=self.law.name, translator=tr_name and SimpleNamespace(name=tr_name)),
            device=self.devices[i],
            k=self.k,
            dt=self.dt,
            frame=SimpleNamespace(
                info=None if self.info is None else SimpleNamespace(velocity=tuple(map(float, self.info.velocity[i])))
            ),
        )
        return Session.metrics(view, scenario=self.names[i] if scenario is None else scenario, wall_time=wall_time)

    def nbytes(self) -> int:
        """Bytes of the batch state (device arrays, state, sensors, ledger, tracker, hand)."""
        own = sum(a.nbytes for a in (self.theta1, self.theta2, self.omega1, self.omega2, self.coil))
        hand = sum(v.nbytes for v in vars(self.hand).values() if isinstance(v, np.ndarray))
        return own + self.device.nbytes() + self.sensors.nbytes() + self.ledger.nbytes() + self.tracker.nbytes() + hand


def _users(scenarios: Sequence[Scenario]) -> Any:
    """The scenarios' simulated users as one batch (None if no scenario names a user)."""
    specs = [getattr(sc, "user", None) for sc in scenarios]
    if all(u is None for u in specs):
        return None
    if any(u is None or u.model != "follower" for u in specs):
        raise ValueError("a batch with simulated users needs a follower for every member")
    return BatchFollowers([u.params for u in specs], [u.seed for u in specs])


def _item(value: Any, i: int) -> Any:
    """Member i of a per-member book as the scalar's Python type (list for rows, number else)."""
    if isinstance(value, np.ndarray):
        if value.ndim == 2:
            return [float(x) for x in value[i]]
        x = value[i]
        return int(x) if np.issubdtype(value.dtype, np.integer) else float(x)
    return value

