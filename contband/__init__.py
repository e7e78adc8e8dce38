"""contband: continuation and bifurcation analysis of nonlinear periodic vibrations.

Harmonic balance (Fourier--Galerkin--Newton with AFT) and pseudo-arclength continuation
for backbones, forced responses and parameter studies, with the geometrically nonlinear
axially moving string in vacuum (and, with :mod:`contband.systems.fluid`, in air) of
Koivurova & Laukkanen, J. Sound Vib. 324 (2009) 903--915 [KL09].
"""

from contband._core.errors import ArchiveError as ArchiveError
from contband._core.errors import ArchiveFormatError as ArchiveFormatError
from contband._core.errors import ArchiveLockedError as ArchiveLockedError
from contband._core.errors import ArchiveWriteError as ArchiveWriteError
from contband._core.errors import ContbandError as ContbandError
from contband._core.errors import ContbandWarning as ContbandWarning
from contband._core.errors import ModelError as ModelError
from contband._core.errors import NoSolutionError as NoSolutionError
from contband._core.errors import ParameterError as ParameterError
from contband._core.errors import PathError as PathError
from contband._core.errors import ResourceError as ResourceError
from contband._core.errors import SingularJacobianError as SingularJacobianError
from contband._core.status import Status as Status
from contband._core.threads import get_threads as get_threads
from contband._core.threads import limit_threads as limit_threads
from contband._core.threads import set_threads as set_threads
from contband.analyses._common import defaults as defaults
from contband.analyses.backbone import backbone as backbone
from contband.analyses.fold import fold_continuation as fold_continuation
from contband.analyses.outputs import amplitude as amplitude
from contband.analyses.outputs import time_history as time_history
from contband.analyses.response import forced_response as forced_response
from contband.analyses.shapes import deflection_at as deflection_at
from contband.analyses.supercritical import rotating_wave as rotating_wave
from contband.analyses.supercritical import supercritical_backbone as supercritical_backbone
from contband.analyses.surface import Surface as Surface
from contband.analyses.surface import surface as surface
from contband.analyses.sweep import parameter_continuation as parameter_continuation
from contband.analyses.tracer import HarmonicControl as HarmonicControl
from contband.continuation.branch import Branch as Branch
from contband.continuation.branch import Point as Point
from contband.continuation.natural import NaturalParameter as NaturalParameter
from contband.continuation.options import NewtonOptions as NewtonOptions
from contband.continuation.options import StepOptions as StepOptions
from contband.continuation.pseudo_arclength import PseudoArclength as PseudoArclength
from contband.discretizations.harmonic_balance import HarmonicBalance as HarmonicBalance
from contband.io.archive import load as load
from contband.io.archive import write as write
from contband.systems._base import Excitation as Excitation
from contband.systems._base import LinearDerivative as LinearDerivative
from contband.systems._base import Parameter as Parameter
from contband.systems._base import System as System
from contband.systems.coupled_duffing import CoupledDuffing as CoupledDuffing
from contband.systems.duffing import Duffing as Duffing
from contband.systems.fluid.band import BandInAir as BandInAir
from contband.systems.linear import linear_modes as linear_modes
from contband.systems.string.kirchhoff import KirchhoffString as KirchhoffString
from contband.systems.string.vacuum import VacuumString as VacuumString

__version__ = "0.1.0"
