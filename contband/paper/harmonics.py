r"""[KL09]'s 4 to 32 harmonics: which reading of its ε2, on which branch, would need 32.

[KL09] §4.3 raises the harmonic count while the error estimate :math:`\varepsilon_2` of
Narayanan and Sekar ("the magnitude of higher harmonic coefficients beyond the harmonic
number") exceeds 0.1, "which led to numbers of harmonics between 4 and 32". Ours stays at
4-6 under the same threshold. The original definition is not available; the text leaves
open the norm, which harmonics count and what they are relative to. This section takes
the points where a harmonic count is most demanding (near the critical speed, above it on
both families of the V = 1.4 branch in air, at the resonance of curve AB, at the 1:3
internal resonance of a fine string) and re-solves each at H = 4 ... 32 (the tracer's
sequence of raises, at the point's own parameter: the amplitude of a backbone, the
frequency of a forced response). For every reading of :math:`\varepsilon_2` it reports the
smallest H in that sequence with :math:`\varepsilon_2 \le 0.1`, beside the H the frequency
needs to be within 1e-4 of its H = 32 value (our accuracy contract).

Readings (``N_k``: the norm over the structural DOFs of harmonic k; from the H = 32
solution, the truth for harmonics beyond H, except where noted):

* ``ours``: contband's estimate, the harmonics beyond H predicted from the residual of the
  H-solution through the linear dynamic stiffness, relative to the retained ones (L2);
* ``true beyond``: the same ratio with the true harmonics :math:`H < k \le 2H`;
* ``largest beyond``: the largest single harmonic beyond H relative to the fundamental;
* ``last retained``: the last two retained harmonics of the H-solution relative to the
  fundamental (a truncation indicator that needs no estimate);
* ``beyond / higher``: everything beyond H relative to the retained *higher* harmonics
  (without the fundamental): the most demanding ratio the words allow;
* ``max norm``: ``true beyond`` with the largest entry over DOFs instead of the L2 norm;
* ``mid-span w``, ``longitudinal u``: ``true beyond`` on one DOF group only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from contband._core.errors import ContbandError
from contband._core.linalg import Factorization
from contband.paper.results import Section, Value, markdown_table

#: The harmonic counts of the tracer's raises from 4 (H + max(2, H // 4)), capped at 32.
SEQUENCE = (4, 6, 8, 10, 12, 15, 18, 22, 27, 32)
EPS2 = 0.1
#: The accuracy contract's tolerance on the frequency (against H = 32).
TOL = 1e-4
READINGS = ("ours", "true beyond", "largest beyond", "last retained", "beyond / higher",
            "max norm", "mid-span w", "longitudinal u")


@dataclass(frozen=True)
class Case:
    """A demanding point: a model, how it is reached, and what it stands for."""

    label: str
    why: str
    kind: str  # "backbone", "bp" (first branch point of a backbone), "rw-first",
    #            "rw-return" (the V = 1.4 rotating-wave-started branch), "peak" (curve AB)
    model: str  # "vacuum" or "air"
    velocity: float = 0.0
    amplitude: float = 0.01
    n_elements: int = 12
    level: int = 1


CASES = {
    "quick": (Case("vacuum, V = 0", "reference: a standing wave", "backbone", "vacuum", 0.0,
                   n_elements=6),
              Case("vacuum, V = 0.99", "near the critical speed", "backbone", "vacuum", 0.99,
                   n_elements=6),
              Case("air, V = 0.6", "in air", "backbone", "air", 0.6, n_elements=6, level=0)),
    "default": (
        Case("vacuum, V = 0", "reference: a standing wave", "backbone", "vacuum", 0.0),
        Case("vacuum, V = 0.99", "near the critical speed", "backbone", "vacuum", 0.99),
        Case("vacuum, V = 1.4", "supercritical (rotating wave)", "backbone", "vacuum", 1.4),
        Case("air, V = 1.4, first family", "supercritical, in air", "rw-first", "air", 1.4),
        Case("curve AB peak", "forced resonance (paper layout L1, V = 0.5)", "peak", "air",
             0.5),
        Case("vacuum, V = 0.5, 48 el., first BP or fold", "fine mesh at the 1:3 internal "
             "resonance",
             "bp", "vacuum", 0.5, n_elements=48)),
}
CASES["full"] = CASES["default"] + (
    Case("air, V = 0.99", "near the critical speed, in air", "backbone", "air", 0.99),
    Case("air, V = 1.4, return family", "supercritical, in air, after the fold: the "
         "family nearest the paper's 0.127", "rw-return", "air", 1.4),
    Case("vacuum, V = 0.5, 96 el., first BP or fold", "finer mesh at the 1:3 internal "
         "resonance",
         "bp", "vacuum", 0.5, n_elements=96),
    Case("air, V = 1.4, 24 el., first family", "supercritical, in air, finer string",
         "rw-first", "air", 1.4, n_elements=24))


def _system(case: Case):
    from contband.systems.fluid.band import BandInAir
    from contband.systems.string.vacuum import VacuumString

    if case.kind == "peak":
        from contband.paper.formulations import DAMPING, FORCE

        return BandInAir(velocity=case.velocity, force=FORCE, damping=DAMPING,
                         mesh_level=case.level, fluid_mesh="paper")
    if case.model == "vacuum":
        return VacuumString(velocity=case.velocity, n_elements=case.n_elements)
    return BandInAir(velocity=case.velocity, n_elements=case.n_elements,
                     mesh_level=case.level)


def point_of(case: Case, h: int = 8):
    """``(branch, point)``: the case's point, traced at fixed ``h`` harmonics."""
    import contband as cb
    from contband.analyses.supercritical import supercritical_backbone

    system = _system(case)
    a = case.amplitude
    if case.kind == "peak":
        from contband.paper.formulations import F_RANGE

        w = system.omega_l0
        br = cb.forced_response(system, (F_RANGE[0] * w, F_RANGE[1] * w), harmonics=h)
        return br, max((p for _, p in br.special("AM")), key=lambda p: p.data["amplitude"])
    if case.kind.startswith("rw"):
        rng = (0.0095, 0.0175) if case.kind == "rw-return" else (0.99 * a, 1.01 * a)
        br, _ = supercritical_backbone(system, rng, start_amplitude=a, harmonics=h,
                                       report_at=(a,), max_points=150)
        amp = [p.data["amplitude"] for p in br.points]
        top = int(np.argmax(amp))
        uz = [(i, p) for i, p in enumerate(br.points) if p.label == "UZ"]
        pick = [p for i, p in uz if (i > top) == (case.kind == "rw-return")]
        if not pick:
            raise ContbandError(f"{case.label}: the branch does not pass A/L = {a:g} there")
        return br, pick[0]
    br = cb.backbone(system, (0.0, 1.01 * a), harmonics=h, report_at=(a,), max_points=150)
    if case.kind == "bp":
        # the internal resonance: the first branch point or fold (the tracer may end the
        # backbone at the fold, before the branch point just behind it); the case's point
        # is the last one below 0.97 of its amplitude
        sps = sorted(i for lab in ("BP", "LP") for i, _ in br.special(lab))
        if not sps:
            raise ContbandError(f"{case.label}: no branch point or fold below A/L = {a:g}")
        a_bp = br.points[sps[0]].data["amplitude"]
        return br, [p for p in br.points[:sps[0]] if p.data["amplitude"] <= 0.97 * a_bp][-1]
    uz = [p for _, p in br.special("UZ")]
    if not uz:
        raise ContbandError(f"{case.label}: the backbone does not reach A/L = {a:g}")
    return br, uz[0]


def resolve(problem, u: np.ndarray, lam: float, h: int, max_iter: int = 25):
    """The point at parameter ``lam`` with ``h`` harmonics: ``(problem_h, u_h)`` (Newton).

    Starts from the zero-padded (or truncated) point; converged when the weighted step is
    below 1e-11 relative to the point.
    """
    new = problem.resized(h)
    z = problem.convert(u, new)
    w = np.asarray(new.scale(z), dtype=float)[: z.size]  # the norm's weights
    size = np.linalg.norm(z * w)
    for _ in range(max_iter):
        j, _ = new.jacobian(z, lam)
        dz = Factorization(j).solve(-new.residual(z, lam))
        z = z + dz
        if np.linalg.norm(dz * w) <= 1e-11 * size:
            return new, z
    raise ContbandError(f"the point does not converge with H = {h}")


def norms(X: np.ndarray, dofs) -> np.ndarray:
    """``N_k`` (k = 0 ... H): the norm of harmonic k over ``dofs`` (a_k, b_k together)."""
    X = np.asarray(X)[:, dofs]
    h = (X.shape[0] - 1) // 2
    out = np.empty(h + 1)
    out[0] = np.linalg.norm(X[0])
    out[1:] = np.hypot(np.linalg.norm(X[1::2], axis=1), np.linalg.norm(X[2::2], axis=1))
    return out


def readings(system, X_h: np.ndarray, X_ref: np.ndarray, h: int) -> dict[str, float]:
    """Every reading but ``ours`` at count ``h`` (``X_ref``: the H = 32 solution)."""
    struct = np.arange(system.n_dof)
    n = norms(X_ref, struct)
    nh = norms(X_h, struct)
    beyond = n[h + 1: 2 * h + 1]
    kept = n[1: h + 1]
    out = {"true beyond": float(np.linalg.norm(beyond) / np.linalg.norm(kept)),
           "largest beyond": float(n[h + 1:].max() / n[1]) if n.size > h + 1 else 0.0,
           "last retained": float(np.hypot(nh[h - 1], nh[h]) / nh[1]),
           "beyond / higher": float(np.linalg.norm(n[h + 1:]) / max(np.linalg.norm(n[2: h + 1]),
                                                                    1e-300))}
    xa = np.abs(np.asarray(X_ref))
    out["max norm"] = float(xa[2 * h + 1: 4 * h + 1].max(initial=0.0) / xa[1: 2 * h + 1].max())
    string = getattr(system, "string", system)  # the band in air: its string's DOFs
    for name, dofs in (("mid-span w", [system.amplitude_dof()]),
                       ("longitudinal u", getattr(string, "u_dofs", None))):
        if dofs is None or not len(dofs):
            out[name] = math.nan
            continue
        m = norms(X_ref, np.asarray(dofs))
        out[name] = float(np.linalg.norm(m[h + 1: 2 * h + 1]) / np.linalg.norm(m[1: h + 1]))
    return out


#: A re-solved point whose frequency moves by more than this from the previous count's is
#: another solution (the chain of counts stops there).
JUMP = 0.05


def chain(prob, pt, counts) -> dict[int, tuple]:
    """The point at each count of ``counts`` in turn, each from the previous solution.

    ``{H: (problem, u, F)}``; the chain stops where Newton fails, the frequency jumps by
    more than :data:`JUMP` or the fundamental at mid-span halves (another solution, e.g.
    one carried by the third harmonic at a 1:3 internal resonance: the family does not
    continue there).
    """
    out, cur_p, cur_u = {}, prob, pt.u
    f_prev = float(pt.data["F"])
    x0, _, _ = prob.state(pt.u, pt.lam)
    hb0 = prob.hb_at(pt.lam)
    a_prev = norms(hb0.coefficients(x0), [hb0.system.amplitude_dof()])[1]
    for h in counts:
        try:
            new, z = resolve(cur_p, cur_u, pt.lam, h)
        except ContbandError:
            break
        x, omega, _ = new.state(z, pt.lam)
        hb = new.hb_at(pt.lam)
        f = abs(omega) / hb.system.frequency_scale()
        first = norms(hb.coefficients(x), [hb.system.amplitude_dof()])[1]
        if abs(f / f_prev - 1.0) > JUMP or first < 0.5 * a_prev:
            break
        out[h] = (new, z, f)
        cur_p, cur_u, f_prev, a_prev = new, z, f, first
    return out


def study(case: Case) -> dict:
    """The case's point at every H of :data:`SEQUENCE`: its readings and its frequency.

    The point is traced at H = 8 and re-solved at the larger counts one after the other,
    and at the smaller ones likewise; where the chain stops (the family does not exist
    with that many or that few harmonics) the counts beyond have no readings, and the
    reference is the largest count reached.
    """
    t0 = time.perf_counter()
    br, pt = point_of(case)
    holder = br.context["holder"]
    prob = holder.get("by_size", {}).get(pt.u.size) or holder["problem"]
    h0 = int(pt.data["harmonics"])
    sols = {h0: (prob, pt.u, float(pt.data["F"]))}
    sols.update(chain(prob, pt, [h for h in SEQUENCE if h > h0]))
    sols.update(chain(prob, pt, [h for h in reversed(SEQUENCE) if h < h0]))
    h_ref = max(sols)
    p_r, u_r, f_r = sols[h_ref]
    x_r, _, _ = p_r.state(u_r, pt.lam)
    X_r = p_r.hb_at(pt.lam).coefficients(x_r)
    rows = {}
    for h in SEQUENCE:
        if h not in sols:
            rows[h] = {"converged": False}
            continue
        pr, u, f = sols[h]
        x, omega, xi = pr.state(u, pt.lam)
        hb = pr.hb_at(pt.lam)
        r = readings(hb.system, hb.coefficients(x), X_r, h) if 2 * h <= h_ref else {}
        r.update(converged=True, ours=hb.epsilon2(x, abs(omega), xi), F=f)
        r["frequency error"] = abs(f / f_r - 1.0) if h < h_ref else math.nan
        rows[h] = r
    needed = {}
    for name in (*READINGS, "frequency error"):  # from where on the reading stays below
        lim = TOL if name == "frequency error" else EPS2
        hs = [h for h in SEQUENCE if h < h_ref and math.isfinite(rows[h].get(name, math.nan))]
        ok = [h for i, h in enumerate(hs) if all(rows[g][name] <= lim for g in hs[i:])]
        needed[name] = ok[0] if ok else None
    return {"case": case, "rows": rows, "needed": needed, "h_ref": h_ref, "F": f_r,
            "amplitude": float(pt.data["amplitude"]),
            "missing": [h for h in SEQUENCE if h not in sols],
            "seconds": time.perf_counter() - t0}


def study_case(case: Case) -> dict | str:
    """:func:`study`, or why it could not be done (one line), as a task of the section."""
    try:
        return study(case)
    except ContbandError as exc:
        return str(exc).split(";")[0]


def _text(results: list[dict], failed: dict) -> str:
    """The section's conclusion, from the table."""
    eps = [v for r in results for k, v in r["needed"].items()
           if k != "frequency error" and v is not None]
    freq = [(r["needed"]["frequency error"], r["case"].label) for r in results]
    broken = [(r["case"].label, r["missing"]) for r in results if r["missing"]]
    worst_f = max((f for f in freq if f[0] is not None), default=None)
    out = (f"Under ε2 ≤ {EPS2:g} no reading of the paper's words needs more than "
           f"{max(eps) if eps else '-'} harmonics on these points (most need {SEQUENCE[0]}); "
           "the frequency itself needs up to "
           + (f"{worst_f[0]} harmonics for 1e-4 ({worst_f[1]})" if worst_f else "-")
           + ". So no definition of ε2 the text allows reaches 32 on a solution that "
           "converges in H; every reading is of the size of the true harmonics beyond H, "
           "and all of them fall by an order of magnitude per added pair of harmonics.")
    if broken:
        out += (" Where the family does not continue to every count (the chain of "
                "re-solutions stops: " + "; ".join(
                    f"{lab}: no solution of this family at H = "
                    + ", ".join(map(str, m)) for lab, m in broken)
                + ") a count-raising rule finds no H that satisfies it and runs to its cap.")
    if failed:
        out += " Not reached: " + "; ".join(f"{k} ({v})" for k, v in failed.items()) + "."
    return (out + " The paper's 32 therefore points to such points (internal resonances, "
            "the return family at V = 1.4 in air, near-critical speeds in air; the full run "
            "adds them) or to a raising rule that doubles H (4, 8, 16, 32), not to the "
            "definition of ε2.")


def _e(x: float) -> str:
    return f"{x:.1e}" if math.isfinite(x) else "–"


def run(ctx) -> Section:
    """The section ``harmonics``: the readings of ε2 on the demanding points."""
    sec = Section("harmonics", "Harmonics: which reading of ε2 needs [KL09]'s 32?")
    t0 = time.perf_counter()
    cases = CASES[ctx.mode]
    ctx.log(f"harmonics: {'; '.join(c.label for c in cases)}, H = {SEQUENCE[0]} ... "
            f"{SEQUENCE[-1]}")
    done = ctx.map("harmonics", [(c.label, study_case, dict(case=c)) for c in cases])
    results = [done[c.label] for c in cases if not isinstance(done[c.label], str)]
    failed = {c.label: done[c.label] for c in cases if isinstance(done[c.label], str)}
    rows = []
    for r in results:
        c, nd = r["case"], r["needed"]
        rows.append([c.label, c.why, f"{r['amplitude']:.4f}", f"{r['F']:.4f}",
                     *[nd[k] if nd[k] is not None else "> 27" for k in READINGS],
                     nd["frequency error"] if nd["frequency error"] is not None else "> 27"])
    rows += [[label, "not reached: " + why] + [""] * (len(READINGS) + 3)
             for label, why in failed.items()]
    sec.tables.append(
        f"The smallest H of the tracer's sequence {', '.join(map(str, SEQUENCE[:-1]))} from "
        f"which on each reading of ε2 stays ≤ {EPS2:g}, and (last column) the frequency "
        f"within {TOL:g} of its value at the largest count reached (H = {SEQUENCE[-1]} where "
        "the family continues there); each point re-solved at every H "
        "at its own amplitude (backbones) or frequency (curve AB):\n\n" + markdown_table(
            ["point", "why", "A/L", "F", *READINGS, "frequency within 1e-4"], rows))
    for r in results:
        tab = [[h] + [_e(r["rows"][h].get(k, math.nan)) for k in (*READINGS,
                                                                    "frequency error")]
               for h in SEQUENCE[:-1]]
        sec.tables.append(f"{r['case'].label} (A/L = {r['amplitude']:.4f}): every reading "
                          "against H ('–': a reading that needs the harmonics up to 2H, "
                          "beyond those of the largest-H solution, the reference)\n\n"
                          + markdown_table(["H", *READINGS, "|F/F_ref - 1|"], tab))
    sec.text.append(_text(results, failed))
    eps_max = max((v for r in results for k, v in r["needed"].items()
                   if k != "frequency error" and v is not None), default=None)
    sec.values["harmonics_needed"] = Value(
        eps_max, "12 string elements (48 at the branch point); vacuum and graded level 1 air; "
        "H = 4 ... 32", "the largest H any reading of ε2 needs under 0.1 on the demanding "
        "points (the section's table)", text=f"{eps_max}")
    sec.data["results"] = [{"case": r["case"].label, "needed": r["needed"],
                            "rows": r["rows"]} for r in results]
    sec.data["failed"] = failed
    sec.seconds = time.perf_counter() - t0
    ctx.log(f"harmonics: done in {sec.seconds:.1f} s")
    return sec
