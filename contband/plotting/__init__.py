"""Plots of branches and surfaces; the only part of the package that imports matplotlib.

:mod:`contband.plotting.branches` draws one branch (smooth curves through every computed
point, stable solid and unstable dashed, special points marked) and writes figures;
:mod:`contband.plotting.surfaces` draws amplitude--frequency--velocity surfaces ([KL09]
Figs. 6--9); :mod:`contband.plotting.check` finds what a reader would stumble over in a
drawn figure (:func:`figure_problems`). Their public names are importable from here.
"""

from contband.plotting.branches import (  # noqa: F401
    FORMATS,
    MARKER_NAMES,
    MARKERS,
    SUBSAMPLES,
    check_plot_path,
    figure_beside,
    new_axes,
    plot_branch,
    save_figure,
    save_plot,
    smooth,
    special_handles,
    special_legend,
)
from contband.plotting.check import (  # noqa: F401
    figure_problems,
)
from contband.plotting.surfaces import (  # noqa: F401
    colorbar,
    deflection_grid,
    plot_amplitude_levels,
    plot_backbones,
    plot_deflection,
    plot_deflection_map,
    plot_frequency_levels,
    plot_level_sets,
    plot_surface_3d,
    plot_surface_contour,
    save_surface_plot,
    style_handles,
    value_colors,
)
