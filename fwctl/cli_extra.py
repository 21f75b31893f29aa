"""Closed-loop sub-commands of the ``fwctl`` CLI (simulate, bench, compare, montecarlo).

Kept apart from :mod:`fwctl.cli` so that the model commands start without importing the harness.
"""

from __future__ import annotations
