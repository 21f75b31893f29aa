"""Linear analysis of the designs: loops with named signals, margins, sensitivities, labelled poles and gains.

Imports only :mod:`fwctl.model` and :mod:`fwctl.design`. :mod:`~fwctl.design.analysis.loops` builds the linear
closed loop of each design from the controller blocks of :mod:`~fwctl.design.analysis.blocks`;
:mod:`~fwctl.design.analysis.margins` computes the margins and sensitivities, :mod:`~fwctl.design.analysis.poles`
labels the closed-loop poles, :mod:`~fwctl.design.analysis.gains` tabulates the gains, and
:mod:`~fwctl.design.analysis.report` assembles one analysis (:func:`~fwctl.design.analysis.report.analyze`).
"""
