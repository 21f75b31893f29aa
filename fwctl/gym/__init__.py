"""The fixed-wing-gym attitude-control benchmark (Bohn et al., ICUAS 2019) on the Skywalker X8.

``testset`` (the 100 scenarios, shipped as JSON), ``protocol`` (closed-loop timing, airspeed schedule,
termination), ``metrics`` (the benchmark's metrics and aggregation), ``pid`` (the benchmark PID),
``controllers`` (fwctl's PID, LQR and MPC at attitude level) and ``benchmark`` (fly a controller through
a test set). The package sits at the level of :mod:`fwctl.sim`: it imports the model and the design
packages, and nothing in ``model`` or ``design`` imports it. See docs/x8.md.
"""
