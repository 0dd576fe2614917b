"""sintercal.report: figures of a calibration run (matplotlib, Agg backend, PNG).

Every figure is drawn from the CSV/HDF5 outputs of the pipeline, so it can be redrawn without
rerunning anything; see :mod:`.plots`.
"""

from .plots import (plot_absorption, plot_corner, plot_iterations, plot_parameters_vs_energy,
                    plot_predictions, plot_predictive, plot_summary)

__all__ = ["plot_absorption", "plot_corner", "plot_iterations", "plot_parameters_vs_energy",
           "plot_predictions", "plot_predictive", "plot_summary"]
