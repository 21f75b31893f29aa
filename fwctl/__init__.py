"""fwctl: design and compare flight controllers for fixed-wing aircraft.

One nonlinear 6-DOF model (:mod:`fwctl.model`) feeds trim, linearization, controller design
(:mod:`fwctl.design`), estimation (:mod:`fwctl.estimation`) and the closed-loop harness
(:mod:`fwctl.sim`).
"""

__version__ = "0.1.0"
