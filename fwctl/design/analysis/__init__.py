"""Linear analysis of the designs: loops with named signals, margins, sensitivities, labelled poles and gains.

Imports only :mod:`fwctl.model` and :mod:`fwctl.design`. :mod:`~fwctl.design.analysis.loops` builds the
linear closed loop of each design; :mod:`~fwctl.design.analysis.margins` computes the margins and
sensitivities; :mod:`~fwctl.design.analysis.report` assembles one analysis (:func:`analyze`).
"""
