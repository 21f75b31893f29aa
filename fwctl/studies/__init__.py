"""Studies: the computations behind fwctl's reports, each returning a typed result with a ``to_json()``.

* :mod:`~fwctl.studies.compare`: the controller comparison (:func:`~fwctl.studies.compare.run_comparison` ->
  :class:`~fwctl.studies.compare.Comparison`), its runs as Dask tasks, and the robustness of its aircraft;
* :mod:`~fwctl.studies.ranking`: the comparison's per-criterion tables, rankings, dominance, radar scores;
* :mod:`~fwctl.studies.robustness`: margins of the designs on the Monte-Carlo perturbation set
  (:class:`~fwctl.studies.robustness.PerturbedMargins`), the linear prediction beside the nonlinear flight
  (:class:`~fwctl.studies.robustness.LinearVsNonlinear`), both per aircraft
  (:class:`~fwctl.studies.robustness.RobustnessStudy`);
* :mod:`~fwctl.studies.montecarlo`: Monte-Carlo campaigns of perturbed aircraft
  (:class:`~fwctl.studies.montecarlo.MonteCarloSummary`), on the resumable campaign runner of
  :mod:`~fwctl.studies.campaign` (:mod:`~fwctl.studies.campaign_run`: one run; :mod:`~fwctl.studies.campaign_store`:
  the records on disk);
* :mod:`~fwctl.studies.gym`: the fixed-wing-gym benchmark of several controllers
  (:class:`~fwctl.studies.gym.GymStudy`);
* :mod:`~fwctl.studies.seeds`: a comparison case over its turbulence seeds (medians, ranges, majority verdict).

Rendering them (Markdown, HTML, figures) is :mod:`fwctl.reports`' and :mod:`fwctl.plotting`'s job.
"""
