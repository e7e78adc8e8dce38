"""[KL09] §4.3, Figs. 6-9 for the string in vacuum: the amplitude-frequency-velocity surface.

Computes, and writes to ``output/surface_<label>.h5``:

* the surface: one backbone A/L(F) per velocity of the grid (Fig. 6), with the Fig. 7
  frequencies and the Fig. 8/9 amplitudes located exactly on every backbone;
* Fig. 7 directly: free vibration at fixed frequency continued in V, for every
  frequency level and velocity window of ``fig7`` (``parameter_continuation(...,
  frequency=F, free=True)``), with points at the grid velocities;
* Fig. 8 directly: free vibration at fixed amplitude (held exactly) continued in V;
* the comparison of both with the surface's level sets (printed), and the Fig. 9 mode
  shapes: spatial phase span, mid-span and span-maximum amplitude of the marked points.

Run ``python studies/surface_string_vacuum/run.py [--quick]``, then ``plot.py [--quick]``
(which reads only the archive). ``main(**QUICK)`` / ``main(**FULL)`` return the results;
``studies/surface_band_air/run.py`` calls the same ``main`` for the band in air.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

import contband as cb
from contband._core.errors import ContbandError
from contband.analyses.shapes import deflection_at
from contband.analyses.surface import Surface, compare_level, surface
from contband.cli.surface import summary

OUT = pathlib.Path(__file__).resolve().parent / "output"

#: Fig. 9: velocities and the two amplitudes drawn at each (1e-4 stands for "A/L ~ 0").
FIG9 = ((0.0, (1e-4, 0.01)), (0.6, (1e-4, 0.01)), (0.99, (1e-4, 0.01)), (1.4, (0.0078, 0.01)))
#: Backbones starting above this F are not the fundamental mode (issue 8): reported as
#: suspect and left out of the figures.
F_SUSPECT = 5.0

GRID = tuple(np.round(np.r_[np.arange(0.0, 0.951, 0.05), 0.97, 0.99, 1.01, 1.03,
                            np.arange(1.05, 1.501, 0.05)], 4))
FULL = dict(model="string", label="vacuum", velocities=GRID, amplitude_max=0.01,
            harmonics="auto", n_elements=12,
            fig7=((0.2, (0.0, 0.99)), (0.5, (0.0, 0.99)), (0.8, (0.0, 0.99)),
                  (1.05, (0.0, 0.99)), (0.2, (1.01, 1.5)), (0.5, (1.01, 1.5))),
            fig8=(0.0025, 0.005, 0.0078, 0.01), fig8_range=(0.0, 1.5))
QUICK = dict(model="string", label="vacuum", velocities=(0.0, 0.6, 0.65, 0.99, 1.4),
             amplitude_max=0.01, harmonics=4, n_elements=6,
             fig7=((0.7, (0.5, 0.8)),), fig8=(0.005,), fig8_range=(0.6, 0.99))


def build(model: str, n_elements: int, mesh_level: int = 1, **extra):
    """The model of the study: ``string`` (vacuum) or ``band`` (air)."""
    if model == "string":
        return cb.VacuumString(n_elements=n_elements, **extra)
    from contband.systems.fluid.band import BandInAir
    return BandInAir(n_elements=n_elements, mesh_level=mesh_level, **extra)


def _first_f(br) -> float:
    return float(br.column("F")[0] if isinstance(br, cb.Branch) else br.columns["F"][0])


def plausible(surf: Surface) -> Surface:
    """The surface without empty backbones and those that start off the fundamental."""
    keep = [i for i, b in enumerate(surf.branches) if len(b) and _first_f(b) <= F_SUSPECT]
    return Surface(surf.velocities[keep], [surf.branches[i] for i in keep], surf.settings)


def fig9_points(surf: Surface, directs) -> list[tuple]:
    """``(V, A/L, source, branch, index)`` of the Fig. 9 points.

    From the surface's located points where a (plausible) backbone has them, else from
    the first pass of a direct fixed-amplitude continuation (Fig. 8) through that speed
    (e.g. supercritical speeds in air, reached at finite amplitude through V = 1);
    ``source = "no branch"`` otherwise.
    """
    out = []
    for v, amps in FIG9:
        for a in amps:
            i = surf.point_index(v, a) if np.any(surf.velocities == v) else None
            if i is not None:
                out.append((v, a, "surface", surf.branch(v), i))
                continue
            hit = None
            for br in directs:
                if br.settings.get("fig8_amplitude") != a:
                    continue
                lam = br.column("lam") if isinstance(br, cb.Branch) else br.columns["lam"]
                j = np.flatnonzero(np.abs(lam - v) <= 1e-10)
                if j.size:
                    hit = (v, a, f"direct {br.name}", br, int(j[0]))
                    break
            out.append(hit or (v, a, "no branch", None, None))
    return out


def _grid(velocities) -> np.ndarray:
    extra = [v for v, _ in FIG9]
    return np.unique(np.round(np.concatenate([np.asarray(velocities, float), extra]), 10))


def main(model="string", label="vacuum", velocities=GRID, amplitude_max=0.01,
         harmonics="auto", eps2=None, n_elements=12, mesh_level=1, fig7=(), fig8=(),
         fig8_range=(0.0, 1.5), reference=None, out=OUT, verbose=True):
    """Compute the surface, the direct Figs. 7/8 and the comparisons; write the archive.

    ``reference``: parameters of a second (thin-line) surface for Fig. 8, e.g. the
    vacuum string next to the band in air. Returns a dict of results.
    """
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    system = build(model, n_elements, mesh_level)
    grid = _grid(velocities)
    fig9_amps = sorted({a for _, amps in FIG9 for a in amps})
    levels_a = sorted(set(fig8) | set(fig9_amps) | {amplitude_max})
    levels_f = sorted({f for f, _ in fig7})
    kw = dict(harmonics=harmonics, eps2=eps2)
    t0 = time.perf_counter()
    surf = surface(system, grid, (0.0, amplitude_max), frequencies=levels_f,
                   amplitudes=levels_a, name=label, **kw)
    t_surface = time.perf_counter() - t0
    suspect = {float(v): _first_f(br) for v, br in zip(surf.velocities, surf.branches)
               if len(br) and _first_f(br) > F_SUSPECT}
    good = plausible(surf)  # comparisons and figures: the fundamental's backbones only
    ws = system.frequency_scale()
    directs, rows7, rows8, notes = [], [], [], []
    t1 = time.perf_counter()
    for k, (f, (v0, v1)) in enumerate(fig7):
        inside = [v for v in grid if v0 <= v <= v1]
        try:
            br = cb.parameter_continuation(system, "velocity", (v0, v1), frequency=f * ws,
                                           free=True, amplitude_max=amplitude_max,
                                           report_at=inside, branch_name=f"{label}:fig7:{k}",
                                           **kw)
        except ContbandError as exc:
            notes.append(f"Fig. 7, F = {f:g} on V {v0:g}..{v1:g}: no curve ({exc})")
            continue
        br.settings["fig7_frequency"] = f
        directs.append(br)
        rows7.extend((f, *r) for r in compare_level(good.frequency_level(f), br, "amplitude"))
    for k, a in enumerate(fig8):
        v0, v1 = fig8_range
        inside = [v for v in grid if v0 < v < v1]
        try:
            br = cb.parameter_continuation(system, "velocity", (v0, v1), amplitude=a,
                                           report_at=inside, branch_name=f"{label}:fig8:{k}",
                                           **kw)
        except ContbandError as exc:
            notes.append(f"Fig. 8, A/L = {a:g}: no curve ({exc})")
            continue
        br.settings["fig8_amplitude"] = a
        directs.append(br)
        rows8.extend((a, *r) for r in compare_level(good.amplitude_level(a), br, "F"))
    t_direct = time.perf_counter() - t1
    shapes = fig9_rows(good, directs)
    ref_surf = None
    branches = surf.archive_branches() + directs
    if reference is not None:
        ref_system = build(**{k: reference[k] for k in ("model", "n_elements")})
        ref_surf = surface(ref_system, _grid(reference.get("velocities", grid)),
                           (0.0, amplitude_max), amplitudes=levels_a,
                           name=reference.get("label", "vacuum"),
                           harmonics=reference.get("harmonics", harmonics))
        branches += ref_surf.archive_branches()
    path = out / f"surface_{label}.h5"
    cb.write(path, branches)
    res = dict(surface=surf, reference=ref_surf, directs=directs, fig7=np.array(rows7),
               fig8=np.array(rows8), fig9=shapes, suspect=suspect, notes=notes,
               refusals=surf.refusals, archive=path,
               timings=dict(surface=t_surface, direct=t_direct,
                            per_backbone=t_surface / max(1, len(surf))))
    if verbose:
        report(res)
    return res


def fig9_rows(surf, directs) -> list[tuple]:
    """``(V, A/L, F, phase span, mid-span A/L, span-max A/L, source)`` or "no branch"."""
    rows = []
    for v, a, source, br, i in fig9_points(surf, directs):
        if br is None:
            rows.append((v, a, "no branch"))
            continue
        d = deflection_at(br, i)
        rows.append((v, a, d.F, d.phase_span, d.amplitude_mid, d.amplitude_span, source))
    return rows


#: Rows differing by more than this (relative) are other solutions, not the level set's.
SAME_SHEET = 1e-8


def agreement(rows) -> list[str]:
    """Summary of ``compare_level`` rows ``(V, level, direct, diff, H level, H direct)``.

    Same H: the rows within ``SAME_SHEET`` measure the exactness of the level sets; the
    others are points where the direct branch, after a fold or branch point, is on
    another sheet of the multivalued surface (the gap between both groups is printed).
    Different H: the truncation error of the smaller count.
    """
    rel = np.abs(rows[:, 3] / rows[:, 1])
    same = rows[:, 4] == rows[:, 5]
    out = []
    on = same & (rel <= SAME_SHEET)
    if on.any():
        out.append(f"same H, same solution: {int(on.sum())} points, max rel. difference "
                   f"{rel[on].max():.1e}")
    off = same & ~on
    if off.any():
        out.append(f"same H, other solution (another sheet of the multivalued surface): "
                   f"{int(off.sum())} points, rel. differences {rel[off].min():.1e} .. "
                   f"{rel[off].max():.1e}")
    if (~same).any():
        out.append(f"different H: {int((~same).sum())} points, rel. differences "
                   f"{rel[~same].min():.1e} .. {rel[~same].max():.1e}")
    return out


def report(res) -> None:
    """Print the study's numbers."""
    s = res["surface"]
    t = res["timings"]
    print(f"surface '{s.settings['name']}': {len(s)} backbones in {t['surface']:.1f} s "
          f"({t['per_backbone']:.2f} s each); direct continuations {t['direct']:.1f} s")
    print(summary(s, t["surface"]))
    for br in res["directs"]:
        lam, f = br.column("lam"), br.column("F")
        fixed = br.settings["fixed"]
        if fixed == "free_frequency":
            what = f"F = {br.settings['fig7_frequency']:g}"
        else:
            a = br.settings["fig8_amplitude"]
            err = np.abs(br.column("amplitude") / a - 1).max()
            what = f"A/L = {a:g}, held to {err:.1e} relative"
        start = f", start {br.settings['start']}" if "start" in br.settings else ""
        a_top = float(np.nanmax(br.column("amplitude")))
        folds = [f"{p.lam:.4f}" for _, p in br.special("LP")
                 if p.data["amplitude"] > 1e-6 * a_top]  # not the linear-limit start
        print(f"  direct {br.name} ({what}{start}): {len(br)} points, V {lam.min():.4f} .. "
              f"{lam.max():.4f}, folds at V = {', '.join(folds) or '-'}; last point "
              f"V = {lam[-1]:.4f} F = {f[-1]:.5f} A/L = {br.column('amplitude')[-1]:.5f} "
              f"H = {int(br.column('harmonics')[-1])} eps2 = {br.column('epsilon2')[-1]:.2g}: "
              f"{br.status.name}")
    for v, why in res["refusals"].items():
        print(f"  V = {v:g}: no branch: {why}")
    for v, f0 in res["suspect"].items():
        print(f"  V = {v:g}: suspect backbone, F(A=0) = {f0:.4g} > {F_SUSPECT:g} is not the "
              "fundamental (issue 8 item 2); left out of the figures")
    for note in res["notes"]:
        print("  " + note)
    for name, rows, col in (("Fig. 7 (A/L at fixed F)", res["fig7"], "A/L"),
                            ("Fig. 8 (F at fixed A/L)", res["fig8"], "F")):
        if rows.size:
            print(f"{name}: direct continuation vs level set at {len(rows)} points")
            for line in agreement(rows[:, 1:]):
                print("  " + line)
            for lev, v, ref, val, diff, h1, h2 in rows:
                print(f"    level {lev:<7g} V = {v:5.3f}  {col} surface {ref:.8g} (H={h1:.0f})"
                      f"  direct {val:.8g} (H={h2:.0f})  diff {diff:+.1e}")
    print("Fig. 9 points: V, A/L, F, phase span [rad], mid-span A/L, span-max A/L (ratio)")
    for r in res["fig9"]:
        if r[2] == "no branch":
            print(f"    V = {r[0]:4.2f} A/L = {r[1]:<7g} no branch")
        else:
            v, a, f, span, mid, top, source = r
            print(f"    V = {v:4.2f} A/L = {a:<7g} F = {f:.5f}  span {span:.4f}  mid {mid:.6f}"
                  f"  max {top:.6f} ({top / mid:.3f})  [{source}]")
    print(f"wrote {res['archive']}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="coarse and short (smoke test)")
    main(**(QUICK if p.parse_args().quick else FULL))
