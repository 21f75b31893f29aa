"""Structured tuning of the built-in designs to requirements (``fwctl tune``), on the linear closed loop of
:mod:`fwctl.design.analysis`.

* :mod:`~fwctl.design.tuning.requirements`: the goals, their TOML file with units (defaults shipped as
  ``fwctl/data/requirements.toml``, the aircraft file's optional ``[requirements]`` table over them);
* :mod:`~fwctl.design.tuning.parameters`: the tunable parameters, found in the design settings dataclasses;
* :mod:`~fwctl.design.tuning.objective`: the goals' values on the closed loop (worst over perturbed aircraft) and
  their normalized score;
* :mod:`~fwctl.design.tuning.optimizer`: multi-start bounded Nelder-Mead on log-parameters;
* :mod:`~fwctl.design.tuning.design_file`: the ``[design.<controller>]`` file ``fwctl tune --out`` writes;
* :mod:`~fwctl.design.tuning.derivation`: how a shipped design was derived (its ``[design.<controller>.derivation]``
  table) and its re-derivation (``fwctl tune --rederive``).
"""
