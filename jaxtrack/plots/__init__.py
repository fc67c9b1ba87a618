"""Figures (the library never imports them): the paper's figures, the active runs, the sweeps.

``from jaxtrack import plots; plots.plot_figure3(...)`` reaches the paper's figures directly.
"""

from jaxtrack.plots.figures import plot_comparison as plot_comparison
from jaxtrack.plots.figures import plot_figure3 as plot_figure3
from jaxtrack.plots.figures import plot_track as plot_track
from jaxtrack.plots.figures import quasi_static_lat_accel as quasi_static_lat_accel
from jaxtrack.plots.figures import sections as sections
