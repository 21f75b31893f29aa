"""Reports: Markdown, HTML and figures of the studies' results (:mod:`fwctl.studies`): the controller comparison
and its robustness section, the fixed-wing-gym section, Monte-Carlo campaign summaries, and the seed simulation
project. The gym section calls its study (:func:`fwctl.studies.gym.run_gym_study`) before rendering it; the seed
project computes its trim, linear models and modes with :mod:`fwctl.model` directly."""
