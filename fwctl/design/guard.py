"""Guarding a user's controller at every call: the harness cannot trust code it did not write.

:class:`GuardedController` wraps the controller that a ``module:Factory`` reference builds
(:func:`fwctl.design.plugin.make_user_controller`). Every ``step`` is checked, not only the first: an exception
(``SystemExit`` included), an output of the wrong shape or with a non-finite value, and a step slower than the
wall-clock budget each raise :class:`ControllerFault`, which names the controller, the simulated time and the
cause and keeps the user's own traceback. The closed-loop harness ends that run with the fault as its reason;
a comparison or a campaign records it and goes on with every other run. Whatever the controller writes to
stdout is captured (so that ``--json`` output stays JSON) and repeated on stderr, one prefixed line each.
fwctl's own controllers are not wrapped: they are tested, and their steps stay on the fast path.
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import time
import traceback
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import NU

__all__ = ["ControllerFault", "DEFAULT_STEP_BUDGET_S", "GuardedController", "captured_stdout"]

#: Default wall-clock budget of one controller step [s]: generous (a 100 Hz loop has 0.01 s), so that only a
#: controller that hangs or sleeps trips it, never a slow machine.
DEFAULT_STEP_BUDGET_S = 2.0


class ControllerFault(RuntimeError):
    """A user controller failed during a run.

    Attributes
    ----------
    controller : str
        The controller's name.
    t : float
        Simulated time of the failing call [s] (NaN for ``reset``).
    cause : str
        What went wrong, in one line.
    user_traceback : str
        The traceback of the controller's own exception ("" when the fault is in its output or its timing).
    """

    def __init__(self, controller: str, t: float, cause: str, user_traceback: str = "") -> None:
        self.controller, self.t, self.cause, self.user_traceback = controller, t, cause, user_traceback
        when = "in reset()" if math.isnan(t) else f"at t = {t:.3f} s"
        super().__init__(f"controller {controller!r} {when}: {cause}")


@contextlib.contextmanager
def captured_stdout(name: str) -> Any:
    """Capture what is printed to stdout inside the block and repeat it on stderr as ``[name] line`` lines."""
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            yield buf
    finally:
        text = buf.getvalue()
        if text:
            for line in text.rstrip("\n").split("\n"):
                print(f"[{name} stdout] {line}", file=sys.stderr)


class GuardedController:
    """A controller whose every call is checked (see the module docstring); otherwise it is the one it wraps.

    Parameters
    ----------
    inner : object
        A controller satisfying :class:`~fwctl.design.protocol.Controller` (checked by the caller).
    step_budget_s : float
        Wall-clock budget of one ``step`` call [s]; a slower step is a :class:`ControllerFault`.

    Notes
    -----
    Attributes other than ``step``, ``reset`` and ``stats`` (``dt``, ``name``, ``linear_blocks``, ...) are the
    inner controller's. ``step_into`` is deliberately not forwarded: the harness calls the checked ``step``.
    """

    def __init__(self, inner: Any, step_budget_s: float = DEFAULT_STEP_BUDGET_S) -> None:
        if not (math.isfinite(step_budget_s) and step_budget_s > 0):
            raise ValueError(f"step_budget_s must be a finite time > 0 s, got {step_budget_s!r}")
        self._inner = inner
        self._name = str(getattr(inner, "name", type(inner).__name__))
        self._budget = float(step_budget_s)
        self._fault: ControllerFault | None = None

    @property
    def inner(self) -> Any:
        """The wrapped controller."""
        return self._inner

    def __getattr__(self, attr: str) -> Any:
        if attr == "step_into" or attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(self._inner, attr)

    def _fail(self, t: float, cause: str, tb: str = "") -> ControllerFault:
        self._fault = ControllerFault(self._name, t, cause, tb)
        return self._fault

    def reset(self, t0: float = 0.0) -> None:
        """The inner ``reset(t0)``, guarded like :meth:`step`."""
        self._fault = None
        try:
            with captured_stdout(self._name):
                self._inner.reset(t0)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - any failure of user code is reported as its own
            raise self._fail(math.nan, _describe(exc), traceback.format_exc()) from None

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """The inner ``step(t, y, ref)``, its output checked: a float array of shape (4,) with finite values.

        Raises
        ------
        ControllerFault
            If the inner step raises (or calls ``sys.exit``), returns something else, or exceeds the budget.
        """
        t0 = time.perf_counter()
        try:
            with captured_stdout(self._name):
                u = self._inner.step(t, y, ref)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - any failure of user code is reported as its own
            raise self._fail(t, _describe(exc), traceback.format_exc()) from None
        elapsed = time.perf_counter() - t0
        if elapsed > self._budget:
            raise self._fail(t, f"step() took {elapsed:.3g} s, beyond the budget of {self._budget:g} s a step")
        try:
            arr = np.asarray(u, dtype=float)
        except (TypeError, ValueError):
            raise self._fail(t, f"step() must return {NU} inputs (delta_e, delta_a, delta_r, delta_t), got "
                             f"{type(u).__name__}") from None  # fmt: skip
        if arr.shape != (NU,):
            raise self._fail(t, f"step() must return an array of shape ({NU},) (delta_e, delta_a, delta_r, "
                             f"delta_t), got shape {arr.shape}")  # fmt: skip
        if not np.all(np.isfinite(arr)):
            raise self._fail(t, f"step() returned non-finite inputs {np.array2string(arr, precision=4)}")
        return arr

    def stats(self) -> dict[str, Any]:
        """The inner ``stats()``, plus ``fault`` and ``fault_traceback`` when the run ended on a fault."""
        try:
            with captured_stdout(self._name):
                out = dict(self._inner.stats())
        except (Exception, SystemExit) as exc:  # noqa: BLE001
            out = {"stats_error": _describe(exc)}
        if self._fault is not None:
            out["fault"] = str(self._fault)
            if self._fault.user_traceback:
                out["fault_traceback"] = self._fault.user_traceback
        return out


def _describe(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r})"
    return f"raised {type(exc).__name__}: {exc}".splitlines()[0]
