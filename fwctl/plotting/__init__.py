"""Figures of fwctl's objects and study results, drawn into :class:`matplotlib.figure.Figure` objects.

Every function takes ``ax=None`` (one axes) or ``fig=None`` (a figure it lays out itself), draws there or into a
new figure, and returns the figure; :func:`fwctl.plotting.figure.save_figure` writes one. Nothing here uses
pyplot or selects a backend, so importing fwctl leaves a notebook's backend alone; the CLI selects a file backend
(:func:`fwctl.plotting.figure.use_file_backend`) when it writes figures.

Modules: :mod:`~fwctl.plotting.runs` (closed-loop runs), :mod:`~fwctl.plotting.analysis` (Bode, Nyquist, S / T,
poles of a linear analysis), :mod:`~fwctl.plotting.compare` (the comparison's radar chart),
:mod:`~fwctl.plotting.robustness` (margins over the perturbed set, linear prediction beside the flight),
:mod:`~fwctl.plotting.montecarlo` (histograms of a campaign), :mod:`~fwctl.plotting.gym` (the fixed-wing-gym
benchmark), :mod:`~fwctl.plotting.modes` (an excited mode, nonlinear beside linear), :mod:`~fwctl.plotting.figure`
(new figures, saving).
"""
