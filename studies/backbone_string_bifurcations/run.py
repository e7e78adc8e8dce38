"""Branch points along the vacuum-string backbones: where, which mode, and how they converge.

The linear moving string is exactly commensurate, omega_n = n omega_1 (physics notes §1,
§8 items 9-10), so every harmonic k of the mode-1 backbone is resonant with mode k. This
study traces the mode-1 backbones at V = 0.5 and 0.8 with a fixed harmonic count,
reports every fold (LP) and branch point (BP) with A/L, F = omega/omega_l0 and the
modes that take part, follows the secondary branches, and tabulates the first special
points against the mesh (``n_elements``) and the harmonic count ``H``.

Which mode takes part is read from an energy decomposition on the linear modes of the
gyroscopic FE model (:class:`ModalBasis`): harmonic ``k`` of the solution (or of the second
tangent at a BP, i.e. the direction of the crossing branch) is projected on the state-space
eigenvectors, which are orthogonal in the energy inner product ``diag(K, M)`` because the
gyroscopic matrix is skew. Labels: ``w3`` = third transverse mode (forward, positive
frequency), ``w3-`` its negative-frequency partner, ``u1`` = first longitudinal mode;
``k3w3`` = harmonic 3 in mode w3. Sine modes are not used: the moving-string modes are
complex (travelling), and a sine projection smears one mode over several sines.

The FE spectrum is only approximately commensurate: delta_n = omega_n / (n omega_1) - 1
is O(h^2) (exactly (n^2 - 1)(pi h/L)^2/24 + O(h^4) at V = 0 for the consistent-mass P1
string). The table relates the location of the special points to this detuning; see
docs/stability.md ("Branch points of the vacuum-string backbones").

Writes to ``output/``: ``bifurcations.h5`` (every branch with its settings, the special
points with their modal content and the FE detuning; full states for the main and
secondary branches), ``convergence.csv`` (one row per special
point), ``convergence.txt`` (the summary printed at the end), and the plots of
``plot.py`` (``backbones.png``, ``convergence.png``).

Usage: ``python run.py`` (full: 26 backbones and 8 secondary branches, about 8 minutes on
one core) or ``python run.py --quick`` (24 elements, H = 8, V = 0.5 only; about 15 s, used
by the tests).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import pathlib
import time

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.switching import second_tangent, switch_branch

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"

#: Full study: main backbones at 48 elements, H = 12 (H-converged there, see the table).
FULL = dict(
    velocities=(0.5, 0.8), n_elements=48, harmonics=12, amplitude=0.05,
    max_points={0.5: 70, 0.8: 150},
    grid={0.5: ((12, 24, 48, 96), (4, 6, 8, 12, 16)), 0.8: ((24, 48, 96), (8, 12))},
    secondary_points=40, max_switches=6,
)
#: Quick run for the tests (< 60 s): V = 0.5, 24 elements, H = 8, a 2 x 2 grid.
QUICK = dict(
    velocities=(0.5,), n_elements=24, harmonics=8, amplitude=0.02,
    max_points={0.5: 60}, grid={0.5: ((12, 24), (4, 8))},
    secondary_points=30, max_switches=3,
)


# -- modal content ------------------------------------------------------------------------
class ModalBasis:
    r"""Linear modes of a conservative gyroscopic system, orthonormal in the energy norm.

    For :math:`M\ddot q + G\dot q + Kq = 0` with :math:`G^T = -G`, :math:`K, M > 0`, the
    state matrix :math:`A = [0, I; -M^{-1}K, -M^{-1}G]` is skew-adjoint in
    :math:`\langle y, z\rangle = y^H \operatorname{diag}(K, M) z`, so its eigenvectors
    :math:`z_j = [\varphi_j; \lambda_j\varphi_j]` are orthogonal and a state splits into
    modal energies that add up to the total :math:`y^H \operatorname{diag}(K, M) y`.
    """

    def __init__(self, system: cb.System) -> None:
        M, C, K = system.mass(), system.damping(), system.stiffness()
        n = M.shape[0]
        a = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
        lam, z = sla.eig(a)
        order = np.lexsort((np.abs(lam.imag), lam.imag < 0))  # forward modes first, ascending
        lam, z = lam[order], z[:, order]
        self.weight = sla.block_diag(K, M)
        z = z / np.sqrt(np.einsum("ij,ik,kj->j", z.conj(), self.weight, z).real)
        self.eigenvalues, self.vectors, self.n_dof = lam, z, n
        is_w = np.zeros(n, dtype=bool)
        is_w[system.w_dofs] = True
        counts: dict[tuple[str, bool], int] = {}
        names = []
        for j in range(2 * n):
            phi = z[:n, j]
            field = "w" if np.sum(np.abs(phi[is_w]) ** 2) > np.sum(np.abs(phi[~is_w]) ** 2) else "u"
            backward = bool(lam[j].imag < 0)
            counts[field, backward] = counts.get((field, backward), 0) + 1
            names.append(f"{field}{counts[field, backward]}" + ("-" if backward else ""))
        self.names = names
        self.transverse = np.array([nm[0] == "w" for nm in names])

    def energy(self, coefficients: np.ndarray, omega: float) -> np.ndarray:
        r"""Energy of harmonic ``k`` in mode ``j``, shape ``(H + 1, 2 n_dof)``.

        ``coefficients`` has rows :math:`a_0, a_1, b_1, \dots` (:math:`q = \sum a_k\cos k\tau
        + b_k\sin k\tau`); harmonic :math:`k` is the complex state
        :math:`[Q_k;\ ik\omega Q_k]`, :math:`Q_k = a_k - ib_k`.
        """
        x = np.asarray(coefficients)
        h = (x.shape[0] - 1) // 2
        out = np.zeros((h + 1, 2 * self.n_dof))
        for k in range(h + 1):
            q = x[0].astype(complex) if k == 0 else x[2 * k - 1] - 1j * x[2 * k]
            y = np.concatenate([q, 1j * k * omega * q])
            out[k] = np.abs(self.vectors.conj().T @ (self.weight @ y)) ** 2
        return out

    def dominant(self, coefficients: np.ndarray, omega: float, count: int = 3):
        """The ``count`` largest ``(k, mode name, energy share)`` of a coefficient array."""
        e = self.energy(coefficients, omega)
        flat = np.argsort(e.ravel())[::-1][:count]
        total = e.sum()
        return [(int(i // e.shape[1]), self.names[i % e.shape[1]], float(e.ravel()[i] / total))
                for i in flat]

    def asymmetry(self, coefficients: np.ndarray, omega: float) -> float:
        """Share of the transverse energy in even harmonics.

        The string is invariant under :math:`w \\to -w`; the mode-1 backbone has the
        spatio-temporal symmetry :math:`w(\\tau + \\pi) = -w(\\tau)` (odd harmonics in w
        only), so this share is zero on it (to rounding) and non-zero on the branches
        that break the symmetry at a BP.
        """
        e = self.energy(coefficients, omega)[:, self.transverse]
        return float(e[0::2].sum() / e.sum())


def describe(content) -> str:
    """``'k3w3 45% + k1w1 42%'`` from :meth:`ModalBasis.dominant` output."""
    return " + ".join(f"k{k}{name} {share:.0%}" for k, name, share in content)


def fe_detuning(system: cb.System, n_max: int = 4) -> dict[int, float]:
    """Linear detuning of the FE spectrum, :math:`\\omega_n/(n\\omega_1) - 1`, n = 2..n_max."""
    omega = cb.linear_modes(system, n_modes=n_max).omega
    return {n: float(omega[n - 1] / (n * omega[0]) - 1.0) for n in range(2, n_max + 1)}


# -- one backbone with its special points ---------------------------------------------------
def annotate(branch: cb.Branch, system: cb.System, basis: ModalBasis) -> list[dict]:
    """Add the ``asymmetry`` column and describe the special points of ``branch``.

    Returns one record per LP/BP: index, label, A/L, F, the dominant modal content of the
    solution (``state``) and, at a BP, of the second tangent (``crossing``).
    """
    n_dof = system.n_dof
    records = []
    for i, p in enumerate(branch.points):
        if not np.isfinite(p.lam):  # the exact linear limit (A = 0)
            p.data["asymmetry"] = 0.0
            continue
        problem = branch.context["holder"]["by_size"][p.u.size]
        x, omega, _ = problem.state(p.u, p.lam)
        coeffs = np.asarray(x).reshape(-1, n_dof)
        p.data["asymmetry"] = basis.asymmetry(coeffs, omega)
        if p.label not in ("LP", "BP"):
            continue
        rec = dict(index=i, label=p.label, A=float(p.data["amplitude"]), F=float(p.data["F"]),
                   state=basis.dominant(coeffs, omega))
        if p.label == "BP":
            t2 = second_tangent(problem, p)
            rec["crossing"] = basis.dominant(t2[:-3].reshape(-1, n_dof), omega)
        records.append(rec)
    return records


def run_backbone(velocity: float, n_elements: int, harmonics: int, amplitude: float,
                 max_points: int, role: str = "grid") -> tuple[cb.Branch, dict]:
    """Trace one backbone and describe it; return the branch and a summary record."""
    system = cb.VacuumString(velocity=velocity, n_elements=n_elements)
    basis = ModalBasis(system)
    t0 = time.perf_counter()
    # followed through the 1:3 resonance fold (the study describes the branch beyond it)
    branch = cb.backbone(system, (0.0, amplitude), harmonics=harmonics, max_points=max_points,
                         name=f"backbone_V{velocity}_ne{n_elements}_H{harmonics}",
                         resonance="follow")
    elapsed = time.perf_counter() - t0
    special = annotate(branch, system, basis)
    detuning = fe_detuning(system)
    record = dict(V=velocity, n_elements=n_elements, H=harmonics, time=elapsed,
                  n_points=len(branch), message=branch.message,
                  F0=float(branch.points[0].data["F"]),
                  max_amplitude=float(np.nanmax(branch.column("amplitude"))),
                  detuning=detuning, special=special)
    branch.settings.update(study_role=role, study_velocity=velocity,
                           study_n_elements=n_elements, study_harmonics=harmonics,
                           fe_detuning={str(k): v for k, v in detuning.items()},
                           special_points=special, elapsed_s=elapsed)
    branch.context["basis"], branch.context["system"] = basis, system
    return branch, record


def secondary_branches(branch: cb.Branch, max_points: int, max_switches: int):
    """Switch at (up to ``max_switches``) BPs of ``branch``; one direction each.

    At a symmetry-breaking pitchfork the two directions :math:`\\pm t_2` give mirror
    images (:math:`w \\to -w`), with identical A/L and F (checked in the tests).
    """
    system, basis = branch.context["system"], branch.context["basis"]
    out = []
    for i, _ in branch.special("BP")[:max_switches]:
        t0 = time.perf_counter()
        sec = switch_branch(branch, i, max_points=max_points,
                            name=f"{branch.name}_from_BP{i}")
        sec.settings.update(study_role="secondary", study_parent=branch.name,
                            special_points=annotate(sec, system, basis),
                            elapsed_s=time.perf_counter() - t0)
        out.append(sec)
    return out


# -- tables ----------------------------------------------------------------------------------
CSV_FIELDS = ("V", "n_elements", "H", "delta2", "delta3", "delta4", "F0", "order", "label",
              "A_over_L", "F", "state", "crossing", "time_s", "n_points", "message")


def csv_rows(records: list[dict]) -> list[dict]:
    """One row per special point (one row with empty point fields for runs without any)."""
    rows = []
    for r in records:
        base = dict(V=r["V"], n_elements=r["n_elements"], H=r["H"],
                    delta2=f"{r['detuning'][2]:.6e}", delta3=f"{r['detuning'][3]:.6e}",
                    delta4=f"{r['detuning'][4]:.6e}", F0=f"{r['F0']:.6f}",
                    time_s=f"{r['time']:.1f}", n_points=r["n_points"], message=r["message"])
        if not r["special"]:
            rows.append({**base, "order": "", "label": "none",
                         "A_over_L": f"> {r['max_amplitude']:.4f} (range end)", "F": "",
                         "state": "", "crossing": ""})
        for j, s in enumerate(r["special"]):
            rows.append({**base, "order": j + 1, "label": s["label"], "A_over_L": f"{s['A']:.6f}",
                         "F": f"{s['F']:.6f}", "state": describe(s["state"][:2]),
                         "crossing": describe(s.get("crossing", [])[:2])})
    return rows


def key_points(record: dict, share: float = 0.7) -> dict:
    """The first LP, the first BP, and the first BP on the mode-3 part of the branch.

    The last one is the first BP after the first LP at which harmonic 3 of mode w3 holds
    most (``share``) of the energy: the branch has turned into the 1:3 resonance.
    """
    sp = record["special"]
    lp = next((s for s in sp if s["label"] == "LP"), None)
    bp = next((s for s in sp if s["label"] == "BP"), None)
    after = sp[sp.index(lp) + 1:] if lp is not None else []
    bp3 = next((s for s in after if s["label"] == "BP"
                and tuple(s["state"][0][:2]) == (3, "w3") and s["state"][0][2] >= share), None)
    return dict(LP=lp, BP=bp, BP3=bp3)


def _fmt_point(s, crossing=True) -> str:
    if s is None:
        return "-"
    text = f"{s['A']:.5f} / {s['F']:.4f}"
    if crossing and "crossing" in s:
        text += f" [{describe(s['crossing'][:2])}]"
    return text


def summary(records: list[dict]) -> str:
    """The convergence tables and observed rates as text."""
    lines = []
    for v in sorted({r["V"] for r in records}):
        rs = sorted((r for r in records if r["V"] == v), key=lambda r: (r["n_elements"], r["H"]))
        lines += [f"V = {v}: first special points along the mode-1 backbone "
                  f"(A/L / F; [modes of the crossing branch at a BP])", ""]
        lines.append(f"{'ne':>4} {'H':>3} {'delta2':>9} {'delta3':>9} {'F0':>8}  "
                     f"{'LP (fold)':<24} {'first BP':<50} {'first BP on the k3w3 part':<50}"
                     f" {'time':>6}")
        for r in rs:
            kp = key_points(r)
            lp = _fmt_point(kp["LP"], crossing=False)
            if kp["LP"] is None and kp["BP"] is None:
                lp = f"none up to A/L = {r['max_amplitude']:.4f}"
            lines.append(f"{r['n_elements']:>4} {r['H']:>3} {r['detuning'][2]:9.2e} "
                         f"{r['detuning'][3]:9.2e} {r['F0']:8.5f}  {lp:<24} "
                         f"{_fmt_point(kp['BP']):<50} {_fmt_point(kp['BP3']):<50}"
                         f" {r['time']:5.1f}s")
        lines.append("")
        lines += rates(rs)
        lines.append("")
    return "\n".join(lines)


def rates(records: list[dict]) -> list[str]:
    """Observed mesh rates of the fold, each mesh at its largest H (skipped if no fold)."""
    best: dict[int, dict] = {}
    for r in records:
        if r["H"] >= best.get(r["n_elements"], {}).get("H", 0):
            best[r["n_elements"]] = r
    skipped = [ne for ne in sorted(best) if key_points(best[ne])["LP"] is None]
    best = {ne: r for ne, r in best.items() if ne not in skipped}
    meshes = sorted(best)
    note = [f"  (no fold at the largest H for {skipped} elements)"] if skipped else []
    if len(meshes) < 2:
        return ["(fewer than two meshes with a fold: no rate)"] + note
    out = ["mesh rates of the fold (largest H per mesh; p = log(x_coarse/x_fine)/log(h ratio)):"]
    out += note
    for a, b in zip(meshes, meshes[1:]):
        ra, rb = best[a], best[b]
        la, lb = key_points(ra)["LP"], key_points(rb)["LP"]
        q = math.log(b / a)
        out.append(
            f"  {a:>3} -> {b:>3} el: A_LP {la['A']:.5f} -> {lb['A']:.5f} (p = "
            f"{math.log(la['A'] / lb['A']) / q:.2f}); F_LP - F0 {la['F'] - ra['F0']:.5f} -> "
            f"{lb['F'] - rb['F0']:.5f} (p = "
            f"{math.log((la['F'] - ra['F0']) / (lb['F'] - rb['F0'])) / q:.2f}); delta3 "
            f"{ra['detuning'][3]:.2e} -> {rb['detuning'][3]:.2e} (p = "
            f"{math.log(ra['detuning'][3] / rb['detuning'][3]) / q:.2f})")
    if len(meshes) >= 3:
        a1, a2, a3 = (key_points(best[m])["LP"]["A"] for m in meshes[-3:])
        denom = (a3 - a2) - (a2 - a1)
        if denom != 0:
            out.append(f"  Aitken limit of A_LP from the last three meshes: "
                       f"{a3 - (a3 - a2) ** 2 / denom:+.5f}")
    return out


# -- driver ----------------------------------------------------------------------------------
def main(velocities, n_elements, harmonics, amplitude, max_points, grid, secondary_points,
         max_switches, out=OUT, plot=True):
    """Run the study; return ``(branches, records)`` (records: one dict per backbone)."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    branches, records = [], []
    with threadpool_limits(limits=1):
        for v in velocities:
            meshes, counts = grid.get(v, ((n_elements,), (harmonics,)))
            configs = sorted({(ne, h) for ne in meshes for h in counts} | {(n_elements, harmonics)})
            for ne, h in configs:
                main_run = (ne, h) == (n_elements, harmonics)
                b, rec = run_backbone(v, ne, h, amplitude, max_points[v],
                                      role="main" if main_run else "grid")
                records.append(rec)
                branches.append(b)
                print(f"V={v} ne={ne:3d} H={h:2d}: {len(b):3d} points, {rec['time']:6.1f} s, "
                      f"{b.message}")
                for s in rec["special"]:
                    print(f"    {s['label']} A/L={s['A']:.5f} F={s['F']:.5f}  state: "
                          f"{describe(s['state'][:2])}"
                          + (f"  crossing: {describe(s['crossing'][:2])}" if "crossing" in s
                             else ""))
                if main_run:
                    for sec in secondary_branches(b, secondary_points, max_switches):
                        branches.append(sec)
                        a = sec.column("asymmetry")
                        print(f"    secondary {sec.name}: {len(sec)} points, "
                              f"{sec.settings['elapsed_s']:.1f} s, max even-harmonic share "
                              f"{np.nanmax(a):.3f}; {sec.message}")
    for b in branches:
        b.context.pop("basis", None)
        b.context.pop("system", None)
    # full states for the main and secondary branches only (the grid keeps its tables)
    coefficients = [[] if b.settings.get("study_role") == "grid"
                    else [p.data.get("_x") for p in b.points] for b in branches]
    cb.write(out / "bifurcations.h5", branches, coefficients=coefficients)
    rows = csv_rows(records)
    with open(out / "convergence.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = summary(records)
    (out / "convergence.txt").write_text(text + "\n")
    (out / "records.json").write_text(json.dumps(records, indent=1, default=str))
    print()
    print(text)
    if plot:
        _plot_module().plot(out / "bifurcations.h5", out)
    return branches, records


def _plot_module():
    spec = importlib.util.spec_from_file_location("bif_plot", HERE / "plot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="24 elements, H = 8, V = 0.5 (< 60 s)")
    ap.add_argument("--out", type=pathlib.Path, default=OUT)
    ap.add_argument("--case", nargs=3, metavar=("V", "N_EL", "H"), default=None,
                    help="only one backbone (e.g. 0.8 48 16, the runs docs/stability.md "
                    "quotes beyond the study's grid): print its special points")
    ap.add_argument("--amplitude", type=float, default=0.05, help="with --case: A/L range end")
    args = ap.parse_args()
    t_start = time.perf_counter()
    if args.case:
        v, n_el, h = float(args.case[0]), int(args.case[1]), int(args.case[2])
        _, rec = run_backbone(v, n_el, h, args.amplitude, 200, role="case")
        for sp in rec["special"]:
            print(f"{sp['label']:3s} {_fmt_point(sp)}")
        print(f"{rec['n_points']} points, {rec['message']}; {rec['time']:.0f} s")
    else:
        main(**(QUICK if args.quick else FULL), out=args.out)
    print(f"total {time.perf_counter() - t_start:.0f} s")
