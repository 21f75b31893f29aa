"""A user's own controller, named on the command line as ``module:Factory`` or ``path/to/file.py:Factory``.

The factory is any callable ``factory(aircraft, trim, lin) -> Controller`` taking the
:class:`~fwctl.model.params.Aircraft`, the design :class:`~fwctl.model.trim.TrimPoint` and the
:class:`~fwctl.model.linearize.LinearModel` at that trim. The object it returns must satisfy the
:class:`~fwctl.design.protocol.Controller` protocol (``dt``, ``name``, ``reset``, ``step``, ``stats``);
:func:`check_controller` says precisely what is missing. A module is imported by name (it must be importable,
e.g. on ``PYTHONPATH``, in every process that flies it: Dask workers included); a file is imported from its path,
which works in any process of the same machine.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fwctl.design.guard import DEFAULT_STEP_BUDGET_S, GuardedController, captured_stdout
from fwctl.design.protocol import Controller
from fwctl.model.linearize import LinearModel
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint

__all__ = ["ControllerSpecError", "is_factory_spec", "load_factory", "check_controller", "make_user_controller"]

_FILE_MODULES: dict[str, Any] = {}


class ControllerSpecError(ValueError):
    """A ``module:Factory`` controller cannot be imported, built, or does not satisfy the protocol."""


def is_factory_spec(name: str) -> bool:
    """Whether a controller name is a ``module:Factory`` (or ``file.py:Factory``) reference."""
    return ":" in name


def load_factory(spec: str) -> Callable[..., Any]:
    """The callable named by ``module:Factory`` or ``path/to/file.py:Factory`` (``Factory`` may be dotted), or the
    factory of an exported C controller ``c:DIR`` (:func:`fwctl.design.c_library.c_library_factory`).

    Raises
    ------
    ControllerSpecError
        If the module or file cannot be imported or has no such callable.
    """
    if spec.startswith("c:"):  # an exported C library (fwctl export): fwctl.design.c_library
        from fwctl.design.c_library import c_library_factory

        try:
            return c_library_factory(spec)  # type: ignore[no-any-return]
        except ValueError as exc:
            raise ControllerSpecError(f"controller {spec!r}: {exc}") from None
    mod_name, _, attr = spec.rpartition(":")
    if not mod_name or not attr:
        raise ControllerSpecError(f"controller {spec!r}: expected module:Factory or path/to/file.py:Factory")
    if mod_name.endswith(".py"):
        path = Path(mod_name).resolve()
        if not path.is_file():
            raise ControllerSpecError(f"controller {spec!r}: no such file {mod_name}")
        key = str(path)
        module = _FILE_MODULES.get(key)
        if module is None:
            loader_spec = importlib.util.spec_from_file_location(f"fwctl_user_{path.stem}", path)
            if loader_spec is None or loader_spec.loader is None:
                raise ControllerSpecError(f"controller {spec!r}: cannot import {mod_name}")
            module = importlib.util.module_from_spec(loader_spec)
            try:
                with captured_stdout(spec):
                    loader_spec.loader.exec_module(module)
            except SystemExit as exc:
                raise ControllerSpecError(f"controller {spec!r}: importing {mod_name} called sys.exit({exc.code!r})"
                                          ) from None  # fmt: skip
            except Exception as exc:  # noqa: BLE001 - any import failure is reported as the user's
                raise ControllerSpecError(f"controller {spec!r}: importing {mod_name} failed: "
                                          f"{type(exc).__name__}: {exc}") from exc  # fmt: skip
            _FILE_MODULES[key] = module
    else:
        if "/" in mod_name or "\\" in mod_name or mod_name.startswith("."):
            raise ControllerSpecError(f"controller {spec!r}: {mod_name!r} is neither a module name (dotted, on "
                                      "PYTHONPATH) nor a Python file (path/to/file.py)")  # fmt: skip
        try:
            module = importlib.import_module(mod_name)
        except ImportError as exc:
            raise ControllerSpecError(f"controller {spec!r}: cannot import module {mod_name!r} ({exc}); it must "
                                      f"be importable (on PYTHONPATH), or name a file: path/to/file.py:{attr}") from exc
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerSpecError(f"controller {spec!r}: {mod_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ControllerSpecError(f"controller {spec!r}: {attr} is not callable")
    return obj  # type: ignore[no-any-return]


#: Controller kinds (a controller's optional ``kind`` attribute): ``"tracking"`` follows altitude, course, airspeed
#: and sideslip references (``simulate``, ``compare``, ``montecarlo``, ``mission``, ``analyze``; the default when a
#: controller declares none), ``"attitude"`` follows roll, pitch and airspeed targets (``fwctl gym``; it must say so).
KINDS = ("tracking", "attitude")


def check_controller(obj: Any, where: str, methods: tuple[str, ...] = ("reset", "step", "stats"),
                     protocol: str = "Controller protocol (fwctl.design.protocol)",
                     kind: str = "tracking") -> Controller:
    """Return ``obj`` if it satisfies the :class:`~fwctl.design.protocol.Controller` protocol.

    Parameters
    ----------
    obj : object
        What the factory returned.
    where : str
        How to name the controller in the message (its spec).
    methods : tuple of str
        The methods it must have (default the Controller protocol's; the gym's attitude protocol has no
        ``stats``).
    protocol : str
        The protocol's name in the message.
    kind : str
        The kind of controller the command flies (:data:`KINDS`); a controller's ``kind`` attribute must match it,
        and an attitude controller must declare it.

    Raises
    ------
    ControllerSpecError
        Naming ``where`` and every missing or wrong member (``dt`` must be a positive number [s], ``name`` a
        string, each of ``methods`` a callable).
    """
    problems = []
    dt = getattr(obj, "dt", None)
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not (math.isfinite(dt) and dt > 0):
        problems.append(f"dt must be a positive sample period [s], got {dt!r}" if hasattr(obj, "dt") else "no dt")
    if not isinstance(getattr(obj, "name", None), str):
        problems.append("no name (a str)" if not hasattr(obj, "name") else f"name must be a str, got {obj.name!r}")
    for meth in methods:
        if not callable(getattr(obj, meth, None)):
            problems.append(f"no {meth}() method")
    if problems:
        raise ControllerSpecError(f"controller {where}: the {type(obj).__name__} it returned does not satisfy the "
                                  f"{protocol}: {'; '.join(problems)}")  # fmt: skip
    declared = getattr(obj, "kind", None)
    if declared is not None and declared not in KINDS:
        raise ControllerSpecError(f"controller {where}: the {type(obj).__name__} it returned has kind {declared!r}; "
                                  f"kind must be one of {', '.join(KINDS)}")  # fmt: skip
    if (declared or "tracking") != kind:
        what = {"tracking": "altitude / course / airspeed references (fwctl simulate, compare, montecarlo, mission, "
                            "analyze)", "attitude": "roll / pitch / airspeed targets (fwctl gym)"}  # fmt: skip
        said = f"declares kind = {declared!r}" if declared else "declares no kind (so it is a tracking controller)"
        raise ControllerSpecError(f"controller {where}: the {type(obj).__name__} it returned {said}, but this "
                                  f"command flies {kind} controllers, which follow {what[kind]}"
                                  + ("; an attitude controller says kind = \"attitude\"" if kind == "attitude" else "")
                                  )  # fmt: skip
    return obj  # type: ignore[no-any-return]


def make_user_controller(spec: str, ac: Aircraft, tp: TrimPoint, lin: LinearModel,
                         methods: tuple[str, ...] = ("reset", "step", "stats"),
                         protocol: str = "Controller protocol (fwctl.design.protocol)",
                         step_budget_s: float = DEFAULT_STEP_BUDGET_S, kind: str = "tracking") -> Controller:
    """Build the controller named by ``spec`` (``module:Factory``) for ``ac`` at ``tp``.

    Parameters
    ----------
    spec : str
        ``module:Factory`` or ``path/to/file.py:Factory``.
    ac : Aircraft
        Aircraft.
    tp : TrimPoint
        Design trim.
    lin : LinearModel
        Linearization at ``tp``.
    methods, protocol : optional
        What the result must provide (see :func:`check_controller`).
    step_budget_s : float
        Wall-clock budget of one step [s] (:class:`~fwctl.design.guard.GuardedController`).
    kind : str
        The kind the command flies (:data:`KINDS`), checked by :func:`check_controller`.

    Returns
    -------
    GuardedController
        The factory's controller, checked at every call (:mod:`fwctl.design.guard`).

    Raises
    ------
    ControllerSpecError
        Import failure, a factory that raises, or a result that is not a Controller.
    """
    factory = load_factory(spec)
    try:
        with captured_stdout(spec):
            ctrl = factory(ac, tp, lin)
    except SystemExit as exc:  # the factory must not end the process (it would kill a Dask worker)
        raise ControllerSpecError(f"controller {spec!r}: factory(aircraft, trim, lin) called sys.exit({exc.code!r})"
                                  ) from None  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - the user's factory failed: say so, with its message
        tb = sys.exc_info()[2]
        raise ControllerSpecError(f"controller {spec!r}: factory(aircraft, trim, lin) raised "
                                  f"{type(exc).__name__}: {exc}").with_traceback(tb) from exc  # fmt: skip
    return GuardedController(check_controller(ctrl, repr(spec), methods, protocol, kind), step_budget_s)
