"""Studies: the computations behind fwctl's reports, each returning a typed result with a ``to_json()``.

:mod:`~fwctl.studies.gym` (the fixed-wing-gym benchmark of several controllers). Rendering them (Markdown, HTML,
figures) is :mod:`fwctl.reports`' and :mod:`fwctl.plotting`'s job.
"""
