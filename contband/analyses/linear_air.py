"""Moved to :mod:`contband.systems.fluid.linear_air` (band physics); the old path still works."""

from contband.systems.fluid.linear_air import complex_eigenvalue as complex_eigenvalue
from contband.systems.fluid.linear_air import linear_frequency as linear_frequency
from contband.systems.fluid.linear_air import modal_mass_ratio as modal_mass_ratio
from contband.systems.fluid.linear_air import (
    static_added_mass_matrix as static_added_mass_matrix,
)
