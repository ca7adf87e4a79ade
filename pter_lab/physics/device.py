"""The P-TER device: kinematics, inertia, joint limits, actuator and sensor specs.

Angles θ1, θ2 (rad) of the two primary links about the common base axis, from +x,
counter-clockwise. The forearm is parallel to link 2, so the handle is at
x(θ) = l1·u(θ1) + l2·u(θ2) with u(a) = (cos a, sin a). The joint-space inertia of every
parallelogram five-bar with both drives on one axis is
M(θ) = [[m11, m12·cos(θ1−θ2)], [m12·cos(θ1−θ2), m22]].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from pter_lab.config import Fields, bound, load_yaml
from pter_lab.errors import InputError

ACTUATORS: tuple[str, ...] = ("brake1", "brake2", "clutch_direct", "clutch_inverting")
DATA = Path(__file__).resolve().parent.parent / "data"
DEFAULT_DEVICE_FILE = DATA / "pter.yaml"
BUILT_IN_DEVICES: tuple[str, ...] = ("default", "decoupled")
"""Device names that are not files: the bundled devices :meth:`Device.load` knows."""
MIN_INERTIA = bound("inertia").low
"""Smallest m11, m22 a device file may give or its bodies may add up to (kg·m²)."""
MAX_COUPLING = 0.999
"""Largest |m12| / √(m11·m22) a device file may give (1 is a singular inertia)."""


@dataclass(frozen=True)
class ActuatorSpec:
    """One friction actuator (brake or clutch)."""

    max_torque: float = 6.0
    """Saturation c_max of the capacity (N·m)."""
    time_constant: float = 0.015
    """First-order coil lag from command to capacity (s); 0 means none."""
    residual: float = 0.01
    """Drag capacity when the coil is off (N·m); 0 means none."""


@dataclass(frozen=True)
class SensorSpec:
    """The sensors of the real P-TER (potentiometers, differentiated and filtered velocity, strain gauge)."""

    angle_bits: int = 12
    """Potentiometer ADC resolution (bits)."""
    angle_range_deg: float = 340.0
    """Electrical range of the potentiometers (deg)."""
    angle_noise_deg: float = 0.02
    """Standard deviation of the angle noise (deg)."""
    velocity_cutoff_hz: float = 40.0
    """Cut-off of the first-order low-pass after numerical differentiation (Hz)."""
    force_noise_N: float = 0.1
    """Standard deviation of the tip-force sensor noise (N)."""


@dataclass(frozen=True)
class JointLimits:
    """Joint limits (rad): θ1, θ2 and the elbow angle δ = θ2 − θ1, each (low, high)."""

    theta1: tuple[float, float]
    theta2: tuple[float, float]
    elbow: tuple[float, float]

    def problem(self, theta1: float, theta2: float, tol: float = 1e-9) -> str | None:
        """None when (θ1, θ2) is within the limits, else which limit is broken."""
        for name, value, (lo, hi) in (
            ("theta1", theta1, self.theta1),
            ("theta2", theta2, self.theta2),
            ("elbow", theta2 - theta1, self.elbow),
        ):
            if not lo - tol <= value <= hi + tol:
                return (
                    f"{name} = {math.degrees(value):.2f} deg outside [{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
                )
        return None

    def corner_poses(self) -> list[tuple[float, float]]:
        """Poses (rad) at the limits and in the corners of the feasible set, and its middle:
        the hardest starts for the joint stops (property tests and the fuzz benchmark)."""
        (lo1, hi1), (lo2, hi2), (lo_e, hi_e) = self.theta1, self.theta2, self.elbow
        out = []
        for t1 in (lo1, hi1, 0.5 * (lo1 + hi1), lo2 - lo_e, lo2 - hi_e, hi2 - lo_e, hi2 - hi_e):
            for t2 in (lo2, hi2, t1 + lo_e, t1 + hi_e, t1 + 0.5 * (lo_e + hi_e)):
                if self.problem(t1, t2, tol=0.0) is None:
                    out.append((t1, t2))
        return out


DEFAULT_LIMITS = JointLimits(
    theta1=(math.radians(-60.0), math.radians(150.0)),
    theta2=(math.radians(30.0), math.radians(240.0)),
    elbow=(math.radians(25.0), math.radians(155.0)),
)


@dataclass(frozen=True)
class Device:
    """A P-TER device. Frozen; build it with :meth:`from_yaml` or :meth:`default`."""

    name: str = "P-TER (illustrative parameters)"
    l1: float = 0.30
    """Length of link 1, base axis to elbow (m)."""
    l2: float = 0.30
    """Length of the forearm, elbow to handle (m), parallel to link 2."""
    m11: float = 0.060
    """Inertia constant of θ1 (kg·m²)."""
    m22: float = 0.045
    """Inertia constant of θ2 (kg·m²)."""
    m12: float = 0.012
    """Coupling inertia (kg·m²); 0 is the fully decoupled design."""
    limits: JointLimits | None = DEFAULT_LIMITS
    """Joint limits, or None for a device without stops."""
    actuators: tuple[ActuatorSpec, ...] = field(default_factory=lambda: (ActuatorSpec(),) * 4)
    """The four actuators in the order of :data:`ACTUATORS`."""
    sensors: SensorSpec = field(default_factory=SensorSpec)
    source: str = "built-in"
    """File the device was read from (for messages)."""

    def __post_init__(self) -> None:
        if self.m11 * self.m22 - self.m12 * self.m12 <= 0.0 or self.m11 <= 0.0:
            raise InputError(self.source, "inertia", f"m11={self.m11}, m22={self.m22}, m12={self.m12}",
                             "a positive-definite inertia: m11 > 0, m22 > 0, m12² < m11·m22")  # fmt: skip

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def default(cls) -> Device:
        """The bundled P-TER device file."""
        return cls.from_yaml(DEFAULT_DEVICE_FILE)

    @classmethod
    def load(cls, spec: str | Path, relative_to: str | None = None) -> Device:
        """``"default"``, ``"decoupled"`` (bundled files) or a path to a device file."""
        if str(spec) in BUILT_IN_DEVICES:
            return cls.from_yaml(DATA / ("pter.yaml" if str(spec) == "default" else "pter_decoupled.yaml"))
        p = Path(spec)
        if relative_to is not None and not p.is_absolute():
            p = Path(relative_to).resolve().parent / p
        return cls.from_yaml(p)

    @classmethod
    def from_yaml(cls, path: str | Path) -> Device:
        data, source = load_yaml(path)
        return cls.from_fields(Fields(data, source))

    @classmethod
    def from_fields(cls, f: Fields) -> Device:
        """Validate a device mapping; every number is checked against its physical range
        (``pter_lab.config.BOUNDS``)."""
        f.only("version", "name", "links", "inertia", "bodies", "joint_limits_deg", "actuators", "sensors")
        f.version()
        name = f.name("name", "unnamed device", blank="a name with visible text (or no `name:`)")
        links = f.sub("links")
        links.only("l1", "l2")
        l1 = links.number("l1", within="length")
        l2 = links.number("l2", within="length")
        links.done()
        if f.has("inertia") == f.has("bodies"):
            raise InputError(
                f.source, "inertia", "both or neither of inertia/bodies", "exactly one of `inertia:` or `bodies:`"
            )
        if f.has("inertia"):
            inertia = f.sub("inertia")
            inertia.only("m11", "m22", "m12")
            m11 = inertia.number("m11", within="inertia")
            m22 = inertia.number("m22", within="inertia")
            m12 = inertia.number("m12", within="coupling")
            inertia.done()
            where = "inertia.m12"
        else:
            m11, m22, m12 = Bodies.from_fields(f.sub("bodies")).constants(l1, l2)
            where = "bodies"
            if not (MIN_INERTIA <= m11 and MIN_INERTIA <= m22):
                raise InputError(f.source, where, f"m11 = {m11:g}, m22 = {m22:g} kg·m²",
                                 f"bodies giving m11 and m22 of at least {MIN_INERTIA:g} kg·m²")  # fmt: skip
        # (a few ulps of slack: |m12| written as exactly 0.999·√(m11·m22) rounds either way)
        if abs(m12) > MAX_COUPLING * math.sqrt(m11 * m22) * (1.0 + 4e-16):
            raise InputError(f.source, where, f"m12 = {m12:g} with m11 = {m11:g}, m22 = {m22:g} kg·m²",
                             f"|m12| <= {MAX_COUPLING}·√(m11·m22) (a well-conditioned inertia)")  # fmt: skip
        limits = _limits_from(f)
        acts_f = f.sub("actuators")
        acts_f.only(*ACTUATORS)
        acts = []
        for act in ACTUATORS:
            a = acts_f.sub(act)
            a.only("max_torque", "time_constant", "residual")
            acts.append(
                ActuatorSpec(
                    max_torque=a.number("max_torque", within="max_torque"),
                    time_constant=a.number("time_constant", 0.015, within="time_constant"),
                    residual=a.number("residual", 0.01, within="residual"),
                )
            )
            a.done()
            if acts[-1].residual > acts[-1].max_torque:
                raise a.error("residual", acts[-1].residual, f"at most max_torque ({acts[-1].max_torque})")
        acts_f.done()
        sensors = SensorSpec()
        if f.has("sensors"):
            s = f.sub("sensors")
            s.only("angle_bits", "angle_range_deg", "angle_noise_deg", "velocity_cutoff_hz", "force_noise_N")
            sensors = SensorSpec(
                angle_bits=s.integer("angle_bits", 12, within="angle_bits"),
                angle_range_deg=s.number("angle_range_deg", 340.0, within="angle_range"),
                angle_noise_deg=s.number("angle_noise_deg", 0.02, within="angle_noise"),
                velocity_cutoff_hz=s.number("velocity_cutoff_hz", 40.0, within="cutoff"),
                force_noise_N=s.number("force_noise_N", 0.1, within="force_noise"),
            )
            s.done()
        f.done()
        return cls(name, l1, l2, m11, m22, m12, limits, tuple(acts), sensors, f.source)

    # -- kinematics -----------------------------------------------------------------------
    def handle(self, theta1: float, theta2: float) -> tuple[float, float]:
        """Handle position x(θ) (m)."""
        return (
            self.l1 * math.cos(theta1) + self.l2 * math.cos(theta2),
            self.l1 * math.sin(theta1) + self.l2 * math.sin(theta2),
        )

    def elbow(self, theta1: float) -> tuple[float, float]:
        """Elbow position l1·u(θ1) (m)."""
        return (self.l1 * math.cos(theta1), self.l1 * math.sin(theta1))

    def jacobian(self, theta1: float, theta2: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """J(θ) = ∂x/∂θ (m/rad), rows (x, y)."""
        return (
            (-self.l1 * math.sin(theta1), -self.l2 * math.sin(theta2)),
            (self.l1 * math.cos(theta1), self.l2 * math.cos(theta2)),
        )

    def jacobian_dot(
        self, theta1: float, theta2: float, omega1: float, omega2: float
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """J̇(θ, θ̇) (m/(rad·s)), rows (x, y)."""
        return (
            (-self.l1 * math.cos(theta1) * omega1, -self.l2 * math.cos(theta2) * omega2),
            (-self.l1 * math.sin(theta1) * omega1, -self.l2 * math.sin(theta2) * omega2),
        )

    def elbow_sign(self) -> float:
        """+1 when the device works with δ = θ2 − θ1 in (0, π), −1 for (−π, 0)."""
        if self.limits is None:
            return 1.0
        lo, hi = self.limits.elbow
        return -1.0 if hi <= 0.0 else 1.0

    def inverse_kinematics(
        self, x: float, y: float, *, source: str = "handle", field: str = "handle"
    ) -> tuple[float, float]:
        """Joint angles (rad) that put the handle at (x, y), on the device's elbow branch.

        Raises:
            InputError: the point is out of reach, or reachable only outside the joint limits.
        """
        problem = self.reach_problem(x, y)
        if problem is not None:
            raise InputError(source, field, f"({x:g}, {y:g}) m", f"a point in the workspace ({problem})")
        return self._ik(x, y)

    def _ik(self, x: float, y: float) -> tuple[float, float]:
        r2 = x * x + y * y
        c = (r2 - self.l1**2 - self.l2**2) / (2.0 * self.l1 * self.l2)
        delta = self.elbow_sign() * math.acos(min(1.0, max(-1.0, c)))
        theta1 = math.atan2(y, x) - math.atan2(self.l2 * math.sin(delta), self.l1 + self.l2 * math.cos(delta))
        if self.limits is not None:  # take the turn of θ1 that lies in its limits, if any
            lo, hi = self.limits.theta1
            for k in (0, 1, -1, 2, -2):
                if lo - 1e-9 <= theta1 + 2 * math.pi * k <= hi + 1e-9:
                    theta1 += 2 * math.pi * k
                    break
        return theta1, theta1 + delta

    def reach_problem(self, x: float, y: float) -> str | None:
        """None when the handle can be at (x, y) within the joint limits, else why not."""
        r = math.hypot(x, y)
        if r > self.l1 + self.l2 or r < abs(self.l1 - self.l2) or r == 0.0:
            lo, hi = abs(self.l1 - self.l2), self.l1 + self.l2
            where = "the base itself, where the handle's angle is undefined" if r == 0.0 else f"radius {r:.6g} m"
            return f"{where}: outside the reach, radius {'(0' if lo == 0.0 else f'[{lo:.6g}'}, {hi:.6g}] m"
        if self.limits is None:
            return None
        return self.limits.problem(*self._ik(x, y))

    # -- dynamics -------------------------------------------------------------------------
    def mass_matrix(self, theta1: float, theta2: float) -> tuple[float, float, float]:
        """M(θ) as its entries (m11, m12·cos(θ1−θ2), m22) (kg·m²)."""
        return (self.m11, self.m12 * math.cos(theta1 - theta2), self.m22)

    SINGULAR = "the arm stretched out, or folded onto the base: the Jacobian is singular there"
    """What :meth:`is_singular` poses are, as messages say it."""

    @staticmethod
    def is_singular(theta1: float, theta2: float) -> bool:
        """J is singular at (θ1, θ2): det J = l1·l2·sin(θ2 − θ1) within |sin| < 1e-6 of 0 (the
        arm stretched out, or folded onto the base); the laws that invert J divide by it."""
        return abs(math.sin(theta2 - theta1)) < 1e-6

    def least_handle_mass(self) -> float:
        """The least effective mass of the handle (kg), in any direction at any pose the joint
        limits allow: the least generalized eigenvalue λ of (M, JᵀJ), i.e. of Λ = J⁻ᵀMJ⁻¹.
        Both matrices depend on the pose through c = cos δ only (δ = θ2 − θ1): M = [[m11,
        m12·c], [m12·c, m22]], JᵀJ = [[l1², l1·l2·c], [l1·l2·c, l2²]], and det(M − λ·JᵀJ) =
        (m11 − λl1²)(m22 − λl2²) − c²·(m12 − λl1l2)² falls as c² grows, so λ is least at the
        largest |cos δ| the elbow limits allow (1 without limits, where JᵀJ is singular and the
        quadratic's smaller root is its only finite one). 0.3609 kg for the bundled device
        (elbow 25°–155°), 0.3506 kg without its limits (tested against a pose grid)."""
        c2 = self._largest_cos_elbow() ** 2
        s1, s2, s12 = self.l1 * self.l1, self.l2 * self.l2, self.l1 * self.l2
        a = s1 * s2 * (1.0 - c2)  # λ²·a − λ·b + e = 0
        b = self.m11 * s2 + self.m22 * s1 - 2.0 * c2 * self.m12 * s12  # > 0 while M is positive definite
        e = self.m11 * self.m22 - c2 * self.m12 * self.m12
        return 2.0 * e / (b + math.sqrt(max(b * b - 4.0 * a * e, 0.0)))  # the smaller root, stable at a = 0

    def _largest_cos_elbow(self) -> float:
        """max |cos δ| over the elbow angles δ = θ2 − θ1 the joint limits allow (1 without)."""
        if self.limits is None:
            return 1.0
        lim = self.limits
        lo = max(lim.elbow[0], lim.theta2[0] - lim.theta1[1])
        hi = min(lim.elbow[1], lim.theta2[1] - lim.theta1[0])
        if math.floor(lo / math.pi) != math.floor(hi / math.pi):
            return 1.0  # the range holds a multiple of π, where |cos δ| = 1 (at an end, the max below is 1)
        return max(abs(math.cos(lo)), abs(math.cos(hi)))

    def centrifugal(self, theta1: float, theta2: float, omega1: float, omega2: float) -> tuple[float, float]:
        """V(θ, θ̇) = (m12·sin(θ1−θ2)·θ̇2², −m12·sin(θ1−θ2)·θ̇1²) (N·m)."""
        s = self.m12 * math.sin(theta1 - theta2)
        return (s * omega2 * omega2, -s * omega1 * omega1)

    def kinetic_energy(self, theta1: float, theta2: float, omega1: float, omega2: float) -> float:
        """½ θ̇ᵀ M(θ) θ̇ (J)."""
        c = self.m12 * math.cos(theta1 - theta2)
        return 0.5 * (self.m11 * omega1 * omega1 + 2.0 * c * omega1 * omega2 + self.m22 * omega2 * omega2)

    def coil_table(self, dt: float) -> tuple[tuple[float, float, float], ...]:
        """Per actuator (c_max, exp(−dt/τ) or 0 without lag, residual): the coil update for dt."""
        table = self._coil_tables.get(dt)
        if table is None:
            table = tuple(
                (a.max_torque, math.exp(-dt / a.time_constant) if a.time_constant > 0.0 else 0.0, a.residual)
                for a in self.actuators
            )
            self._coil_tables[dt] = table
        return table

    @cached_property
    def _coil_tables(self) -> dict[float, tuple[tuple[float, float, float], ...]]:
        return {}

    @cached_property
    def stop_rows(self) -> tuple[tuple[float, float, float], ...]:
        """The joint stops as rows (n1, n2, c) of the constraints n·θ ≥ c (empty without limits)."""
        lim = self.limits
        if lim is None:
            return ()
        return (
            (1.0, 0.0, lim.theta1[0]),
            (-1.0, 0.0, -lim.theta1[1]),
            (0.0, 1.0, lim.theta2[0]),
            (0.0, -1.0, -lim.theta2[1]),
            (-1.0, 1.0, lim.elbow[0]),
            (1.0, -1.0, -lim.elbow[1]),
        )


def _limits_from(f: Fields) -> JointLimits | None:
    value = f.raw("joint_limits_deg", "default")
    if value == "none":
        return None
    if value == "default":
        return DEFAULT_LIMITS
    lim = f.sub("joint_limits_deg")
    lim.only("theta1", "theta2", "elbow")
    out = {}
    for key in ("theta1", "theta2", "elbow"):
        lo, hi = lim.vector(key, 2, within="angle")
        if not lo < hi:
            raise lim.error(key, [lo, hi], "[low, high] with low < high (deg)")
        out[key] = (math.radians(lo), math.radians(hi))
    lim.done()
    elo, ehi = out["elbow"]
    if not (0.0 < elo and ehi < math.pi) and not (-math.pi < elo and ehi < 0.0):  # 0 and ±180 deg: aligned links
        raise lim.error("elbow", [math.degrees(elo), math.degrees(ehi)],
                        "an elbow range inside (0, 180) or (-180, 0) deg: the links must not align")  # fmt: skip
    return JointLimits(**out)


@dataclass(frozen=True)
class Body:
    """A rigid body of the linkage: mass (kg), centre of mass (m, along the body from its
    pivot, signed), central moment of inertia (kg·m²)."""

    mass: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Bodies:
    """The parallelogram's bodies, from which m11, m22, m12 follow.

    link1 turns with θ1 about the base; link2 turns with θ2 about the base and carries the
    coupler at ``link2_length``; the forearm is pivoted at the elbow (the end of link 1) and
    turns with θ2 (its ``com`` measured from the elbow toward the handle); the coupler is
    pivoted at the end of link 2 and turns with θ1 (``com`` from that pivot along link 1's
    direction); a point mass sits at the handle; rotor inertias turn with θ1 and θ2.
    """

    link1: Body
    link2: Body
    link2_length: float
    forearm: Body
    coupler: Body
    handle_mass: float
    rotor1: float
    rotor2: float

    @classmethod
    def from_fields(cls, f: Fields) -> Bodies:
        """Validate a ``bodies:`` mapping (masses, centres of mass, inertias in their ranges)."""
        f.only("link1", "link2", "forearm", "coupler", "handle_mass", "rotor_inertia")

        def body(key: str, *extra: str) -> tuple[Body, Fields]:
            b = f.sub(key)
            b.only("mass", "com", "inertia", *extra)
            out = Body(b.number("mass", within="mass"), b.number("com", within="offset"),
                       b.number("inertia", within="body_inertia"))  # fmt: skip
            return out, b

        link1, b = body("link1")
        b.done()
        l2b, link2 = body("link2", "length")
        length = link2.number("length", within="length")
        link2.done()
        forearm, b = body("forearm")
        b.done()
        coupler, b = body("coupler")
        b.done()
        rotors = f.sub("rotor_inertia", {"theta1": 0.0, "theta2": 0.0})
        rotors.only("theta1", "theta2")
        out = cls(
            link1=link1,
            link2=l2b,
            link2_length=length,
            forearm=forearm,
            coupler=coupler,
            handle_mass=f.number("handle_mass", 0.0, within="mass"),
            rotor1=rotors.number("theta1", 0.0, within="body_inertia"),
            rotor2=rotors.number("theta2", 0.0, within="body_inertia"),
        )
        rotors.done()
        f.done()
        return out

    def constants(self, l1: float, l2: float) -> tuple[float, float, float]:
        """(m11, m22, m12) in kg·m², from the kinetic energy of every body.

        A body whose pivot moves as α·u(θ_A) and that turns with θ_B, with centre of mass at
        c along u(θ_B) from the pivot, has KE = ½m|α θ̇_A u'(θ_A) + c θ̇_B u'(θ_B)|² + ½Iθ̇_B²,
        which adds m·α² to M_AA, m·c² + I to M_BB and m·α·c·cos(θ_A − θ_B) to M_AB.
        """
        b1, b2, fa, cp = self.link1, self.link2, self.forearm, self.coupler
        m11 = b1.mass * b1.com**2 + b1.inertia + self.rotor1
        m22 = b2.mass * b2.com**2 + b2.inertia + self.rotor2
        m11 += fa.mass * l1**2
        m22 += fa.mass * fa.com**2 + fa.inertia
        m12 = fa.mass * l1 * fa.com
        m22 += cp.mass * self.link2_length**2
        m11 += cp.mass * cp.com**2 + cp.inertia
        m12 += cp.mass * self.link2_length * cp.com
        m11 += self.handle_mass * l1**2
        m22 += self.handle_mass * l2**2
        m12 += self.handle_mass * l1 * l2
        return m11, m22, m12
