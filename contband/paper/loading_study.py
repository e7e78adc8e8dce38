"""The air-loading study: the quoted air numbers, their loadings, the plan, the computation.

For each quoted air number (:data:`TARGETS`) the loading (air density, or the wall
distance) that reproduces it is found by Brent's method (:func:`solve`) on several
string meshes and fluid levels (:class:`Plan`, :func:`compute`); the section that
reports it is :mod:`contband.paper.loading`, which re-exports these names.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from contband._core.errors import ContbandError
from contband.paper._common import f0_of_added_mass
from contband.systems.fluid.band import BandInAir
from contband.systems.string.vacuum import VacuumString


@dataclass(frozen=True)
class Target:
    """A quoted air number: its key, the paper's value and the half unit of its last digit."""

    key: str
    paper: float
    half: float
    what: str
    quotes: tuple[str, ...]


#: The paper's air numbers that fix the loading (``quotes``: the report's quote keys).
TARGETS = (
    Target("F0", 0.221, 0.0005, "linear F at V = 0 (the Fig. 7 limit; 'about one fifth')",
           ("fig7_limit_F", "fig2_F0_air", "fig6_air_over_vacuum")),
    Target("F103", 0.17, 0.005, "linear F at V = 1.03", ("F_air_V103_A0",)),
    Target("F14", 0.127, 0.0005, "F at V = 1.4, A/L = 0.01 (rotating wave)",
           ("F_air_V14_A001",)),
)
TARGET = {t.key: t for t in TARGETS}
#: The physical air density (20 °C, 1 atm) and the densities scanned for a bracket.
RHO_AIR = 1.2
SCAN = (1.2, 1.6, 2.0, 2.4, 2.8, 3.4, 4.0, 0.9)
#: Relative tolerance of the loading roots (the quotes' rounding allows 0.4 % ... 3 %).
RTOL = 1e-5


@dataclass(frozen=True)
class Mesh:
    """A resolution of the band in air: string elements, fluid mesh family and level."""

    n_elements: int = 12
    level: int = 1
    layout: str = "graded"

    def band(self, **domain) -> BandInAir:
        """The model (rigid walls; a half model where it is the same mesh: graded)."""
        half = "yes" if self.layout == "graded" and self.level >= 1 else "no"
        return BandInAir(n_elements=self.n_elements, mesh_level=self.level,
                         fluid_mesh=self.layout, half_model=half, **domain)

    @property
    def text(self) -> str:
        """``"12 el., graded L1"``."""
        return f"{self.n_elements} el., {self.layout} L{self.level}"


class Loaded:
    """The three air numbers of one mesh (and domain) as functions of the air density.

    The incompressible added mass is computed once and scaled by :math:`\rho_f`; the air
    is quasi-static here (F < 0.3 is below 6 Hz, the acoustic wavelength is 60 m), which
    :func:`compressibility` checks. Values are cached; NaN where the mode does not exist
    (above V = 1 a coarse string loses it to FE flutter).
    """

    def __init__(self, mesh: Mesh, **domain):
        self.mesh, self.domain = mesh, dict(domain)
        self.band = mesh.band(air_density=1.0, **domain)
        self._unit = None
        self.cache: dict[tuple[str, float], float] = {}
        self.evaluations = 0

    @property
    def unit(self) -> np.ndarray:
        """The incompressible added mass at :math:`\rho_f = 1` (on first use)."""
        if self._unit is None:
            self._unit = self.band.static_added_mass()
        return self._unit

    def value(self, key: str, rho: float) -> float:
        """F of quote ``key`` at density ``rho`` (NaN if that mode does not exist)."""
        ck = (key, round(float(rho), 12))
        if ck not in self.cache:
            self.evaluations += 1
            self.cache[ck] = self._value(key, float(rho))
        return self.cache[ck]

    def _value(self, key: str, rho: float) -> float:
        from contband.analyses.supercritical import rotating_wave
        from contband.systems.linear import string_mode

        s, ma = self.band.string, rho * self.unit
        try:
            if key == "F0":
                return f0_of_added_mass(ma[np.ix_(s.w_dofs, s.w_dofs)], s)
            if key == "F103":
                om, _ = string_mode(s.with_params(velocity=1.03), 1, added_mass=ma)
                return float(om / s.omega_l0)
            band = self.band.with_params(air_density=rho, velocity=1.4)
            return float(rotating_wave(band, 0.01)["F"])
        except ContbandError:
            return math.nan


@dataclass
class Root:
    """The loading that reproduces one quote on one mesh."""

    value: float  # the loading (kg/m³ or m)
    low: float  # the interval the quote's rounding allows
    high: float
    slope: float  # dF/d(loading) there

    @property
    def text(self) -> str:
        """``"1.957 (1.952 ... 1.962)"``."""
        return f"{self.value:.4g} ({self.low:.4g} … {self.high:.4g})"


def solve(f, target: Target, scan, rtol: float = RTOL) -> Root | None:
    """The root of ``f(x) = target.paper`` (Brent), bracketed from the ``scan`` values.

    ``scan`` is visited in order until ``f - paper`` changes sign between two finite
    values adjacent in x; ``None`` when it never does. The interval is
    ``paper -+ half`` mapped through the local slope (a finite difference).
    """
    pts: list[tuple[float, float]] = []
    for x in scan:
        fx = f(x)
        if not math.isfinite(fx):
            continue
        pts.append((x, fx - target.paper))
        pts.sort()
        for (x0, g0), (x1, g1) in zip(pts, pts[1:]):
            if g0 == 0.0:
                return _root(f, x0, target, rtol)
            if g0 * g1 < 0:
                x = brentq(lambda y: f(y) - target.paper, x0, x1, rtol=rtol, xtol=1e-12)
                return _root(f, x, target, rtol)
    return None


def _root(f, x: float, target: Target, rtol: float) -> Root:
    dx = 2e-3 * x
    slope = (f(x + dx) - f(x - dx)) / (2 * dx)
    a, b = x - target.half / slope, x + target.half / slope
    return Root(x, min(a, b), max(a, b), slope)


def richardson(n_elements, values) -> tuple[float, float] | None:
    """``(limit, observed order)`` from the last three string meshes (h halves); or None.

    ``None`` when the differences do not shrink monotonically (no asymptotic range).
    """
    if len(values) < 3 or not all(v is not None and math.isfinite(v) for v in values[-3:]):
        return None
    from contband.paper.convergence import extrapolate

    f1, f2, f3 = values[-3:]
    if (f1 - f2) * (f2 - f3) <= 0 or abs(f2 - f3) >= abs(f1 - f2):
        return None
    h = [1.0 / n for n in n_elements[-3:]]
    return extrapolate(h, [f1, f2, f3])


def minimax(roots: dict[str, Root]) -> tuple[float, float]:
    """``(loading, residual)``: the single loading with the smallest largest relative miss.

    Each quote's relative miss is linearised about its own root,
    :math:`|s_q(x - x_q)|/F_q`; the largest of them is smallest where two lines cross
    (or at a root): that crossing is found on the candidates.
    """
    lines = [(abs(r.slope) / TARGET[k].paper, r.value) for k, r in roots.items()]
    cand = [x for _, x in lines]
    for i, (a1, x1) in enumerate(lines):
        for a2, x2 in lines[i + 1:]:
            cand.append((a1 * x1 + a2 * x2) / (a1 + a2))
    worst = [max(a * abs(x - xq) for a, xq in lines) for x in cand]
    i = int(np.argmin(worst))
    return float(cand[i]), float(worst[i])


# -- the plan and the computation ----------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    """What the loading study computes at one resolution.

    Attributes
    ----------
    string_meshes
        String-element sequence on the graded fluid level 1 (Richardson in the elements).
    fluid_meshes
        Other fluid meshes at 12 elements: the fluid-level check and the paper's layout.
    walls
        Wall distances scanned for the geometric alternative (``z_extent``, m).
    wall_meshes
        String elements of the wall study.
    hb_harmonics
        H of the HB check of the V = 1.4 value at the calibrated loading.
    margin
        Also the box size on every side as a geometric alternative.
    """

    string_meshes: tuple[int, ...] = (12, 24, 48)
    fluid_meshes: tuple[Mesh, ...] = (Mesh(12, 2), Mesh(12, 1, "paper"))
    walls: tuple[float, ...] = (1.0, 0.5, 0.3, 0.2, 0.15, 0.1)
    wall_meshes: tuple[int, ...] = (12, 24)
    hb_harmonics: tuple[int, ...] = (4, 8, 12)
    margin: bool = False


PLANS = {
    "quick": Plan(string_meshes=(12, 24), fluid_meshes=(Mesh(12, 1, "paper"),),
                  walls=(1.0, 0.3, 0.15, 0.1), wall_meshes=(12,), hb_harmonics=()),
    "default": Plan(),
    "full": Plan(string_meshes=(12, 24, 48, 96),
                 fluid_meshes=(Mesh(12, 2), Mesh(12, 3), Mesh(24, 2), Mesh(12, 1, "paper"),
                               Mesh(12, 2, "paper")),
                 wall_meshes=(12, 24, 48), hb_harmonics=(4, 8, 12, 16), margin=True),
}


@dataclass
class Study:
    """Everything :func:`compute` finds; the tables and values are made from it."""

    plan: Plan
    meshes: dict[str, Loaded] = field(default_factory=dict)
    roots: dict[str, dict[str, Root | None]] = field(default_factory=dict)
    calibrated: float = math.nan  # the density reproducing F0 = 0.221, converged
    extrapolated: dict = field(default_factory=dict)
    walls: dict = field(default_factory=dict)
    hb: list = field(default_factory=list)
    compressible: dict = field(default_factory=dict)
    f0_vacuum: float = math.nan
    seconds: float = 0.0


def serial(what: str, cases) -> dict:
    """``{name: function(**kwargs)}`` of ``(name, function, kwargs)`` cases, in turn."""
    return {name: f(**kw) for name, f, kw in cases}


def root_case(mesh: Mesh, key: str) -> tuple[Root | None, dict]:
    """The density reproducing quote ``key`` on ``mesh``, and every value evaluated."""
    lo = Loaded(mesh)
    return solve(lambda r: lo.value(key, r), TARGET[key], SCAN), lo.cache


def values_case(mesh: Mesh, rho: float) -> dict:
    """The three quotes at density ``rho`` on ``mesh`` (a :attr:`Loaded.cache`)."""
    lo = Loaded(mesh)
    for t in TARGETS:
        lo.value(t.key, rho)
    return lo.cache


def compute(plan: Plan, log=lambda line: None, run=serial) -> Study:
    """The whole loading study of a plan.

    ``run(what, cases)`` computes independent ``(name, function, kwargs)`` cases
    (:func:`serial`, or :meth:`contband.paper.context.Context.map` over workers): first
    the densities of every quote on every mesh and the walls, then everything at the
    calibrated density.
    """
    t0 = time.perf_counter()
    st = Study(plan)
    st.f0_vacuum = f0_of_added_mass(0.0, VacuumString())
    meshes = [Mesh(n) for n in plan.string_meshes] + list(plan.fluid_meshes)
    log("loading: densities reproducing each quote on "
        + "; ".join(m.text for m in meshes) + ", and the wall distance as the loading")
    # the finest strings and levels first: they take longest
    first = sorted(([(f"{m.text}: {t.key}", root_case, dict(mesh=m, key=t.key))
                     for m in meshes for t in TARGETS]
                    + [(f"{name} walls", wall_kind, dict(name=name, scan=plan.walls,
                                                          wall_meshes=plan.wall_meshes))
                       for name in _wall_kinds(plan)]),
                   key=lambda c: -_cost(c))
    done = run("loading", first)
    for m in meshes:
        st.meshes[m.text] = lo = Loaded(m)
        st.roots[m.text] = {}
        for t in TARGETS:
            st.roots[m.text][t.key], cache = done[f"{m.text}: {t.key}"]
            lo.cache.update(cache)
    st.walls = {name: done[f"{name} walls"] for name in _wall_kinds(plan)}
    ns = list(plan.string_meshes)
    for t in TARGETS:
        seq = [_val(st.roots[Mesh(n).text][t.key]) for n in ns]
        st.extrapolated[t.key] = richardson(ns, seq)
    f0 = st.extrapolated["F0"]
    st.calibrated = f0[0] if f0 else _val(st.roots[Mesh(ns[-1]).text]["F0"])
    log(f"loading: every quote at the calibrated density {st.calibrated:.4g} on "
        f"{', '.join(map(str, ns))} el., HB at V = 1.4 (H = "
        f"{', '.join(map(str, plan.hb_harmonics)) or 'none'}), compressibility")
    second = ([(f"{n} el. at rho*", values_case, dict(mesh=Mesh(n), rho=st.calibrated))
               for n in sorted(ns, reverse=True)]
              + [(f"HB H = {h}", hb_case, dict(rho=st.calibrated, harmonics=h))
                 for h in sorted(plan.hb_harmonics, reverse=True)]
              + [("compressibility", compressibility, dict(rho=st.calibrated))])
    done = run("loading", second)
    for n in ns:
        st.meshes[Mesh(n).text].cache.update(done[f"{n} el. at rho*"])
    # every quote at the calibrated density on every mesh, and its string limit
    for t in TARGETS:
        seq = [st.meshes[Mesh(n).text].value(t.key, st.calibrated) for n in ns]
        st.extrapolated["at:" + t.key] = richardson(ns, seq)
        seq = [st.meshes[Mesh(n).text].value(t.key, RHO_AIR) for n in ns]
        st.extrapolated["air:" + t.key] = richardson(ns, seq)
    st.hb = [done[f"HB H = {h}"] for h in plan.hb_harmonics]
    for r in st.hb:
        if "failed" in r:
            log(f"loading: HB H = {r['H']} failed: {r['failed']}")
    st.compressible = done["compressibility"]
    st.seconds = time.perf_counter() - t0
    return st


def _cost(case) -> float:
    """A case's relative cost: the rotating wave (F14) grows with the string, a level."""
    kw = case[2]
    if "mesh" not in kw:  # the walls: one fluid mesh per distance tried
        return 40.0 * len(kw["wall_meshes"])
    m = kw["mesh"]
    per = {"F14": 1.0, "F103": 0.1, "F0": 0.05}[kw["key"]]
    return per * m.n_elements ** 2 / 50 + 3.0 ** m.level


def _val(root: Root | None) -> float:
    return math.nan if root is None else root.value


def _wall_kinds(plan: Plan) -> tuple[str, ...]:
    return ("z_extent", "margin") if plan.margin else ("z_extent",)


def wall_kind(name: str, scan, wall_meshes) -> dict:
    """The ``name`` (``z_extent`` or ``margin``) reproducing each quote, per string mesh.

    Every distance is a new fluid mesh (graded L1, the same element counts), at 1.2 kg/m³;
    ``out[n_elements] = {"roots", "at_F0", "meshes"}``. The scan of a finer string starts
    at the coarser one's roots.
    """
    out: dict = {}
    prev: dict[str, Root | None] = {}
    for n in wall_meshes:
        made: dict[float, Loaded] = {}

        def at(d, key, made=made, n=n):
            if d not in made:
                dom = ({"x_margin": d, "y_margin": d, "z_extent": d} if name == "margin"
                       else {name: d})
                made[d] = Loaded(Mesh(n), **dom)
            return made[d].value(key, RHO_AIR)

        roots = {}
        for t in TARGETS:
            p = prev.get(t.key)
            seeded = ((p.value * 0.97, p.value * 1.03) if p else ()) + tuple(scan)
            roots[t.key] = solve(lambda d, k=t.key: at(d, k), t, seeded, rtol=1e-3)
        d0 = roots["F0"].value if roots["F0"] else math.nan
        out[n] = {"roots": roots, "meshes": len(made),
                  "at_F0": {t.key: at(d0, t.key) if math.isfinite(d0) else math.nan
                            for t in TARGETS}}
        prev = roots
    return out


def hb_case(rho: float, harmonics: int) -> dict:
    """The V = 1.4, A/L = 0.01 value by HB (rotating-wave start) at density ``rho``.

    12 elements, graded L1, fixed H; the first (rotating-wave) family's point at 0.01.
    ``failed``: why, where the backbone could not be traced (F and ε2 NaN).
    """
    from contband.analyses.supercritical import rotating_wave, supercritical_backbone

    band = BandInAir(velocity=1.4, air_density=rho)
    est = rotating_wave(band, 0.01)["F"]
    t0 = time.perf_counter()
    row = {"H": harmonics}
    try:
        br, _ = supercritical_backbone(band, (0.0099, 0.0101), start_amplitude=0.01,
                                       harmonics=harmonics, report_at=(0.01,), max_points=30)
        f = [p.data["F"] for p in br.points if p.label == "UZ"]
        f = f[0] if f else min(br.points, key=lambda p: abs(p.data["amplitude"] - 0.01)
                               ).data["F"]
        e2 = max(p.data["epsilon2"] for p in br.points)
    except ContbandError as exc:
        f, e2 = math.nan, math.nan
        row["failed"] = str(exc)
    row.update(F=float(f), rotating_wave=est, epsilon2=float(e2),
               seconds=time.perf_counter() - t0)
    return row


def compressibility(rho: float) -> dict:
    """Coupled (compressible) against incompressible F at V = 0 and 1.03, 12 el. graded L1."""
    from contband.systems.fluid.linear_air import linear_frequency

    band = BandInAir(air_density=rho)
    lo = Loaded(Mesh())
    out = {}
    for key, v in (("F0", 0.0), ("F103", 1.03)):
        try:
            f = linear_frequency(band.with_params(velocity=v))[0]
        except ContbandError:
            f = math.nan
        out[key] = (f, lo.value(key, rho))
    return out
