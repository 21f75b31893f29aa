"""The ``fwctl`` command line (:mod:`fwctl.cli.app`); one module per command group."""

from __future__ import annotations

from fwctl.cli.app import main
from fwctl.cli.common import CLIError

__all__ = ["main", "CLIError"]
