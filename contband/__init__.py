"""contband: continuation and bifurcation analysis of nonlinear periodic vibrations.

Harmonic balance (Fourier--Galerkin--Newton with AFT) and pseudo-arclength continuation
for backbones, forced responses and parameter studies, with the geometrically nonlinear
axially moving string in vacuum (and, with :mod:`contband.systems.fluid`, in air) of
Koivurova & Laukkanen, J. Sound Vib. 324 (2009) 903--915 [KL09].

The public names below are imported on first use (PEP 562), so ``import contband`` is
cheap and a command or script pays only for what it uses (e.g. h5py for archives).
"""

from __future__ import annotations

import importlib
import importlib.util

from contband._version import __version__ as __version__

#: Public name -> the module that defines it.
_PUBLIC = {
    "ArchiveError": "contband._core.errors",
    "ArchiveFormatError": "contband._core.errors",
    "ArchiveLockedError": "contband._core.errors",
    "ArchiveWriteError": "contband._core.errors",
    "ContbandError": "contband._core.errors",
    "ContbandWarning": "contband._core.errors",
    "ModelError": "contband._core.errors",
    "NoSolutionError": "contband._core.errors",
    "ParameterError": "contband._core.errors",
    "PathError": "contband._core.errors",
    "ResourceError": "contband._core.errors",
    "SingularJacobianError": "contband._core.errors",
    "Status": "contband._core.status",
    "get_threads": "contband._core.threads",
    "limit_threads": "contband._core.threads",
    "set_threads": "contband._core.threads",
    "defaults": "contband.analyses._common",
    "backbone": "contband.analyses.backbone",
    "fold_continuation": "contband.analyses.fold",
    "HarmonicControl": "contband.analyses.harmonic_control",
    "amplitude": "contband.analyses.outputs",
    "time_history": "contband.analyses.outputs",
    "forced_response": "contband.analyses.response",
    "deflection_at": "contband.analyses.shapes",
    "rotating_wave": "contband.analyses.supercritical",
    "supercritical_backbone": "contband.analyses.supercritical",
    "Surface": "contband.analyses.surface",
    "surface": "contband.analyses.surface",
    "parameter_continuation": "contband.analyses.sweep",
    "verify": "contband.analyses.verify",
    "Branch": "contband.continuation.branch",
    "Point": "contband.continuation.branch",
    "NaturalParameter": "contband.continuation.natural",
    "NewtonOptions": "contband.continuation.options",
    "StepOptions": "contband.continuation.options",
    "PseudoArclength": "contband.continuation.pseudo_arclength",
    "HarmonicBalance": "contband.discretizations.harmonic_balance",
    "load": "contband.io.archive",
    "write": "contband.io.archive",
    "Excitation": "contband.systems._base",
    "LinearDerivative": "contband.systems._base",
    "Parameter": "contband.systems._base",
    "System": "contband.systems._base",
    "CoupledDuffing": "contband.systems.coupled_duffing",
    "Duffing": "contband.systems.duffing",
    "BandInAir": "contband.systems.fluid.band",
    "linear_modes": "contband.systems.linear",
    "KirchhoffString": "contband.systems.string.kirchhoff",
    "VacuumString": "contband.systems.string.vacuum",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}"):
            return importlib.import_module(f"{__name__}.{name}")  # a subpackage
        raise AttributeError(f"module 'contband' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is a plain lookup
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
