"""The series coding of a saved run (format ``fwctl-run-4``): quantize, predict, difference, LZMA.

Each series (an ``(n,)`` or ``(n, m)`` float array) becomes integers: ``round(a / step)`` per column with a
quantization step (compact), or the float64 bit patterns (exact; also for a series with a non-finite value or a
value beyond :data:`MAX_INT` steps). From a column's integers the coder may subtract a *prediction* made from
series decoded before it (``base``, by name, from :data:`BASES`), then it takes the difference along time of the
order (0, 1 or 2) that makes the column's numbers smallest, zigzags them (small magnitudes, small numbers),
splits their bytes into planes (the zero high bytes form long runs) and compresses them with LZMA. The decoder
undoes each step; a prediction is recomputed from the decoded series, so a value decodes to exactly the integer
that was coded and a loaded value is within half a step of the flown one.

Predictions (:data:`BASES`)
---------------------------
``obs``
    The estimate ``yhat`` from the true observation ``y``: an estimation error is smaller and smoother than the
    signal it is the error of.
``air``
    The turbulence (body-axis gust ``ug, vg, wg``) from the kinematics of the stored state, air data and steady
    wind (:func:`gust_from_air_data`): the gust is the body velocity less the steady wind (rotated to body axes)
    less the air-relative velocity ``Va (cos alpha cos beta, sin beta, sin alpha cos beta)``, to within the
    rounding of those series. It leaves ~1 bit a sample of the ~5 a gust channel costs on its own.

A prediction rounds ``pred / step`` to an integer; the encoder and the decoder compute it from the same decoded
values with the same NumPy functions, so it agrees bit for bit on one machine. Across machines whose ``sin`` or
``cos`` differ in the last bit (a SIMD libm), a prediction could round the other way only where it falls within
~1e-12 of a half step (odds ~1e-8 per file); that sample would load one step off.
"""

from __future__ import annotations

import lzma
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.frames import rotation_body_to_ned
from fwctl.model.state import NOBS, NX, Obs, Wind, X

__all__ = ["BASES", "MAX_INT", "decode", "encode", "gust_from_air_data"]

#: Largest ``|value / step|`` quantized (exact integers in float64, no int64 overflow in differences).
MAX_INT = 2.0**50
#: LZMA preset: 6 (the default) codes the 72 Aerosonde runs of a one-seed comparison 10 % smaller than 1, for
#: ~0.25 s instead of ~0.15 s of CPU a run (measured; 9 with PRESET_EXTREME gains nothing more).
LZMA_PRESET = 6


def gust_from_air_data(
    x: NDArray[np.float64], y: NDArray[np.float64], steady: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The body-axis gust ``(ug, vg, wg)`` [m/s], shape (n, 3), that gives the state ``x`` (n, 12), the
    observation ``y`` (n, 16; Va [m/s], alpha, beta [rad]) and the steady NED wind ``steady`` (n, 3) [m/s]: the
    inverse of :func:`fwctl.model.dynamics.air_data`."""
    R = rotation_body_to_ned(x[:, X.PHI], x[:, X.THETA], x[:, X.PSI])
    wb = [R[0][i] * steady[:, 0] + R[1][i] * steady[:, 1] + R[2][i] * steady[:, 2] for i in range(3)]
    va, alpha, beta = y[:, Obs.VA], y[:, Obs.ALPHA], y[:, Obs.BETA]
    air = (va * np.cos(alpha) * np.cos(beta), va * np.sin(beta), va * np.sin(alpha) * np.cos(beta))
    return np.column_stack([x[:, X.U + i] - wb[i] - air[i] for i in range(3)])


def _full_obs(ctx: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64] | None:
    """The decoded true observation (16 columns), rebuilt from the state when only its extra channels are stored."""
    y, x = ctx.get("y"), ctx.get("x")
    if y is None or y.ndim != 2:
        return None
    if y.shape[1] == NOBS - NX and x is not None and x.shape == (len(y), NX):
        return np.hstack([x, y])
    return y if y.shape[1] == NOBS else None


def _obs_base(ctx: Mapping[str, NDArray[np.float64]], shape: tuple[int, ...]) -> NDArray[np.float64] | None:
    y = _full_obs(ctx)
    return y if y is not None and y.shape == shape else None


def _predict(
    base: str, ctx: Mapping[str, NDArray[np.float64]], partial: NDArray[np.float64] | None, shape: tuple[int, ...]
) -> NDArray[np.float64] | None:
    """The float prediction (same shape as the series, NaN where a column has none) of ``base``; ``partial``:
    the series' columns decoded so far (the steady wind, for ``air``)."""
    if base == "obs":
        return _obs_base(ctx, shape)
    if base == "air":
        y, x = _full_obs(ctx), ctx.get("x")
        if y is None or x is None or partial is None or x.shape != (shape[0], NX) or y.shape[0] != shape[0]:
            return None
        out = np.full(shape, np.nan)
        with np.errstate(all="ignore"):
            out[:, Wind.UG : Wind.WG + 1] = gust_from_air_data(x, y, partial[:, Wind.WN : Wind.WD + 1])
        return out
    raise ValueError(f"unknown prediction {base!r} (known: {', '.join(BASES)})")


#: The predictions a series may be coded against, and the columns each one predicts (None: all).
BASES: dict[str, tuple[int, ...] | None] = {"obs": None, "air": (Wind.UG, Wind.VG, Wind.WG)}


def _zigzag(d: NDArray[np.int64]) -> NDArray[np.uint64]:
    return ((d << 1) ^ (d >> 63)).view(np.uint64)


def _unzigzag(z: NDArray[np.uint64]) -> NDArray[np.int64]:
    return ((z >> np.uint64(1)) ^ (np.uint64(0) - (z & np.uint64(1)))).view(np.int64)


def _diff(a: NDArray[np.int64], order: int) -> NDArray[np.int64]:
    with np.errstate(over="ignore"):  # bit patterns: wrapping differences, undone by wrapping sums
        for _ in range(order):
            a = np.diff(a, axis=0, prepend=np.zeros((1, *a.shape[1:]), np.int64))
    return a


def _bits(z: NDArray[np.uint64]) -> float:
    """A cost proxy of a column's zigzagged numbers: the sum of their bit lengths."""
    return float(np.sum(np.log2(z.astype(float) + 1.0)))


def _rounded(pred: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """``round(pred / q)`` as integers, None where it is not finite or too large."""
    with np.errstate(all="ignore"):
        r = np.rint(pred / q)
    if not np.all(np.isfinite(r)) or (r.size and float(np.max(np.abs(r))) >= MAX_INT):
        return None
    return r.astype(np.int64)


def encode(
    a: NDArray[np.float64],
    step: tuple[float, ...] | None,
    base: str | None = None,
    ctx: Mapping[str, NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.uint8], dict[str, Any], NDArray[np.float64]]:
    """One series as LZMA-compressed byte planes, how to decode it, and its decoded value.

    Parameters
    ----------
    a : ndarray, shape (n,) or (n, m)
        The series.
    step : tuple of float, optional
        Quantization step of each column (units of the series); None: exact.
    base : str, optional
        A prediction of :data:`BASES`, made from the decoded series in ``ctx``; used for a column only where it
        makes the column's numbers smaller.
    ctx : mapping, optional
        Series decoded before this one (the decoded value of each, as :func:`decode` returns it).

    Returns
    -------
    (ndarray of uint8, dict, ndarray)
        The bytes, the codec entry (``shape``, ``step``, ``order`` and ``base`` per column) and the series as
        :func:`decode` will return it (for the predictions of later series).
    """
    a = np.asarray(a, dtype=float)
    n = len(a)
    cols = a.reshape(n, int(np.prod(a.shape[1:], dtype=int)) if a.ndim > 1 else 1)
    m = cols.shape[1]
    q = None if step is None else np.asarray(step, dtype=float)
    if q is not None and (q.shape != (m,) or not np.isfinite(cols).all()
                          or (cols.size and float(np.max(np.abs(cols) / q)) >= MAX_INT)):  # fmt: skip
        q = None
    ints = np.ascontiguousarray(cols).view(np.int64).copy() if q is None else np.rint(cols / q).astype(np.int64)
    decoded = cols.copy() if q is None else ints * q
    use_base = [False] * m
    if q is not None and base is not None and ctx is not None and n:
        pred = _predict(base, ctx, decoded, cols.shape)
        ip = None if pred is None else _rounded(np.where(np.isnan(pred), 0.0, pred), q)
        wanted = BASES[base]
        if ip is not None:
            for j in range(m):
                if (wanted is None or j in wanted) and not np.isnan(pred[:, j]).any():
                    plain = min(_bits(_zigzag(_diff(ints[:, j : j + 1], o))) for o in (0, 1, 2))
                    rel = min(_bits(_zigzag(_diff(ints[:, j : j + 1] - ip[:, j : j + 1], o))) for o in (0, 1, 2))
                    if rel < plain:
                        use_base[j] = True
                        ints[:, j] -= ip[:, j]
    orders = []
    out = np.empty_like(ints)
    for j in range(m):
        cand = [_diff(ints[:, j : j + 1], o) for o in (0, 1, 2)]
        costs = [_bits(_zigzag(c)) for c in cand]
        o = int(np.argmin(costs))
        orders.append(o)
        out[:, j : j + 1] = cand[o]
    planes = np.ascontiguousarray(_zigzag(out).T).view(np.uint8).reshape(m, -1, 8).transpose(0, 2, 1)
    blob = np.frombuffer(lzma.compress(np.ascontiguousarray(planes).tobytes(), preset=LZMA_PRESET), dtype=np.uint8)
    spec = {"shape": list(a.shape), "order": orders, "step": None if q is None else q.tolist(),
            "base": base if any(use_base) else None, "base_cols": [j for j in range(m) if use_base[j]]}  # fmt: skip
    return blob, spec, decoded.reshape(a.shape)


def decode(
    blob: NDArray[np.uint8], spec: Mapping[str, Any], ctx: Mapping[str, NDArray[np.float64]] | None = None
) -> NDArray[np.float64]:
    """Inverse of :func:`encode` (``ctx``: the series decoded before this one, for a prediction).

    Also reads the codec entries of format ``fwctl-run-2`` and ``-3`` (one ``order`` for every column, no
    prediction).
    """
    shape = tuple(int(n) for n in spec["shape"])
    n = shape[0] if shape else 0
    m = int(np.prod(shape[1:], dtype=int)) if len(shape) > 1 else 1
    planes = np.frombuffer(lzma.decompress(blob.tobytes()), dtype=np.uint8).reshape(m, 8, n)
    zz = np.ascontiguousarray(planes.transpose(0, 2, 1)).view(np.uint64).reshape(m, n).T
    d = _unzigzag(zz).copy()
    orders = spec["order"] if isinstance(spec["order"], list) else [int(spec["order"])] * m
    with np.errstate(over="ignore"):
        for j, o in enumerate(orders):
            for _ in range(int(o)):
                d[:, j] = np.cumsum(d[:, j], dtype=np.int64)
    if spec["step"] is None:
        return np.ascontiguousarray(d).view(np.float64).reshape(shape)
    q = np.asarray(spec["step"], dtype=float)
    base, base_cols = spec.get("base"), list(spec.get("base_cols", []))
    if base is not None and base_cols:
        steady = d * q  # the columns without a prediction are final: the steady wind of ``air``
        pred = _predict(str(base), ctx or {}, steady, (n, m))
        ip = None if pred is None else _rounded(np.where(np.isnan(pred), 0.0, pred), q)
        if ip is None:
            raise ValueError(f"prediction {base!r} cannot be made from the decoded series")
        d[:, base_cols] += ip[:, base_cols]
    return (d * q).reshape(shape)
