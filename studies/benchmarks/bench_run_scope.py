"""What per-run reduced bases cost: air backbones with bases per run against one shared basis.

Run from the repository root::

    python studies/benchmarks/bench_run_scope.py [--velocities 0,0.3,0.6,0.9] [--repeats 2]

The fluid's certified reduced basis (decomposed formulation) grows with the frequencies a
branch asks for, and what it returns depends on its content at the level of rounding, so
it lives for one run (:mod:`contband._core.scope`): every backbone of a surface builds its
own (the bits of a backbone no longer depend on which worker computed which backbone
before it). Before, one basis per fluid geometry lived for the whole process and later
backbones reused what earlier ones had built. This script traces the default
reproduction's air backbones (12 string elements, fluid level 1, H adaptive by eps2 = 0.1,
``contband.paper.surfaces_plan``) in one process, both ways, alternating: ``per run``
(each backbone a fresh run, as now) and ``shared`` (all inside one outer run: the old
process-wide basis), and prints CPU times (one BLAS thread), sparse LUs of the fluid and
basis sizes.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import time

from threadpoolctl import threadpool_limits

import contband
from contband._core import scope
from contband.paper.surfaces_plan import plans
from contband.systems.fluid import band as band_module


def backbones(system, velocities, kwargs, shared: bool):
    """CPU seconds, fluid LUs and final basis size of the backbones at ``velocities``."""
    lus, size = 0, 0
    c0 = time.process_time()
    with scope.run(fresh=True) if shared else contextlib.nullcontext():
        for v in velocities:
            with scope.run(fresh=not shared):
                s = system.with_params(velocity=v)
                contband.backbone(s, (0.0, 0.01), **kwargs)
                basis = band_module._basis(s._key)
                if not shared:
                    lus += basis.n_factorizations
                    size = max(size, basis.size)
        if shared:
            lus, size = basis.n_factorizations, basis.size
    return time.process_time() - c0, lus, size


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--velocities", default="0,0.3,0.6,0.9")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    velocities = [float(v) for v in args.velocities.split(",")]
    plan = plans("default")["air"]
    system, kwargs = plan.system(), plan.backbone_kwargs()
    print(f"load before {os.getloadavg()[0]:.2f} (2 cores shared); {len(velocities)} "
          f"backbones, {system.n_fluid} fluid DOFs, {kwargs}")
    times = {"per run": [], "shared": []}
    with threadpool_limits(1):
        for _ in range(args.repeats):
            for name in times:
                t, lus, size = backbones(system, velocities, kwargs, name == "shared")
                times[name].append(t)
                print(f"  {name:8s} CPU {t:6.2f} s, fluid LUs {lus}, largest basis {size}",
                      flush=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"median CPU: per run {med['per run']:.2f} s, shared {med['shared']:.2f} s, "
          f"ratio {med['per run'] / med['shared']:.3f}; load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
