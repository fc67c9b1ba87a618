"""Figures (the library never imports them): the paper's figures, the active runs, the sweeps,
the tuning runs.

``from jaxtrack import plots; plots.plot_figure3(...)`` reaches the paper's figures directly.
"""

from jaxtrack.plots.context import SECTION_COLORS as SECTION_COLORS
from jaxtrack.plots.context import caption as caption
from jaxtrack.plots.context import sections as sections
from jaxtrack.plots.context import shade_sections as shade_sections
from jaxtrack.plots.figures import DPI as DPI
from jaxtrack.plots.figures import UNIT_COLORS as UNIT_COLORS
from jaxtrack.plots.figures import UNIT_LABELS as UNIT_LABELS
from jaxtrack.plots.figures import UNITS as UNITS
from jaxtrack.plots.figures import plot_comparison as plot_comparison
from jaxtrack.plots.figures import plot_figure3 as plot_figure3
from jaxtrack.plots.figures import plot_track as plot_track
from jaxtrack.plots.figures import quasi_static_lat_accel as quasi_static_lat_accel
from jaxtrack.plots.tuning import plot_convergence as plot_convergence
from jaxtrack.plots.tuning import plot_tuned_vs_start as plot_tuned_vs_start
