"""Controllers exported as self-contained C libraries (``fwctl export``), see :mod:`fwctl.export.generate`."""

from fwctl.export.generate import CONTROLLERS, DESIGN_KEYS, EXPORTABLE, ExportResult, build, export_controller

__all__ = ["CONTROLLERS", "DESIGN_KEYS", "EXPORTABLE", "ExportResult", "build", "export_controller"]
