"""Seed 002's simulation project (docs/seed-notes.md section 4.13), complete, as a Markdown report with PNG figures.

1. Trim the Aerosonde at Va = 17 m/s on an R = 150 m orbit.
2. The transfer functions of the chapter.
3. The state-space models (lon, lat, and the alpha / beta forms).
4. The eigenvalues of A_lon and A_lat associated with the phugoid, short period, roll, dutch roll and
   spiral modes, and the modes shown in the simulator (nonlinear response beside the linear prediction).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fwctl.model.dynamics import Model
from fwctl.model.excite import EXCITATIONS, excite
from fwctl.model.linearize import linearize
from fwctl.model.modes import modes
from fwctl.model.params import load_aircraft
from fwctl.model.state import INPUT_NAMES, STATE_NAMES, X
from fwctl.model.transfer import tf_coefficients, transfer_functions
from fwctl.model.trim import trim
from fwctl.plotting.figure import save_figure
from fwctl.plotting.modes import plot_mode_response

__all__ = ["write_seed_project"]


def _mat(name: str, M: np.ndarray, rows: list[str], cols: list[str]) -> list[str]:
    out = [f"**{name}**", "", "| | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    out += [f"| {r} | " + " | ".join(f"{v:.4g}" for v in row) + " |" for r, row in zip(rows, M, strict=True)]
    return out + [""]


def write_seed_project(out_dir: str | Path, Va: float = 17.0, R: float = 150.0, altitude: float = 100.0) -> Path:
    """Run the project and write ``out_dir/seed_project.md`` with figures; returns the report path."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    ac = load_aircraft("aerosonde")
    model = Model(ac)
    tp = trim(model, Va, R=R, altitude=altitude, enforce_limits=False)
    sat = tp.saturated(ac)
    lin = linearize(model, tp)
    k = tf_coefficients(ac, tp)
    tfs = transfer_functions(ac, tp)
    md = ["# Seed simulation project: Aerosonde at Va = 17 m/s, R = 150 m", ""]
    md += ["## 1. Trim", "", f"Newton converged in {tp.iterations} iterations to a residual of {tp.residual:.1e}.", ""]
    md += ["| state | value | | input | value |", "|---|---|---|---|---|"]
    for i in range(12):
        inp = f"{INPUT_NAMES[i]} | {tp.u[i]:.6g}" if i < 4 else " | "
        md.append(f"| {STATE_NAMES[i]} | {tp.x[i]:.6g} | | {inp} |")
    md += ["", f"alpha = {math.degrees(tp.alpha):.3f} deg, beta = {math.degrees(tp.beta):.4f} deg, "
           f"bank phi = {math.degrees(tp.phi):.2f} deg, turn rate {math.degrees(tp.psi_dot):.3f} deg/s.",
           ""]  # fmt: skip
    if sat:
        md += [f"**Note.** With the 2025 Aerosonde parameter set this trim needs {', '.join(sat)} beyond the "
               f"actuator limit (delta_e = {math.degrees(tp.u[0]):.2f} deg against +-25 deg). `trim()` raises "
               "`TrimError` for it by default; the project is run with `enforce_limits=False` so the model can "
               "still be studied there.", ""]  # fmt: skip
    md += ["## 2. Transfer functions", "", "| coefficient | value |", "|---|---|"]
    md += [f"| {name} | {val:.5g} |" for name, val in k.as_dict().items()]
    md += [""]
    for name, tf in tfs.items():
        num = np.poly1d(tf.num[0][0])
        den = np.poly1d(tf.den[0][0])
        md.append(f"- {name}: num {np.array2string(num.coeffs, precision=4)}, den "
                  f"{np.array2string(den.coeffs, precision=4)}")  # fmt: skip
    md += ["", "## 3. State-space models", ""]
    A, B = lin.lon_matrices
    md += _mat("A_lon", A, ["u", "w", "q", "theta", "h"], ["u", "w", "q", "theta", "h"])
    md += _mat("B_lon", B, ["u", "w", "q", "theta", "h"], ["delta_e", "delta_t"])
    A, B = lin.lat_matrices
    md += _mat("A_lat", A, ["v", "p", "r", "phi", "psi"], ["v", "p", "r", "phi", "psi"])
    md += _mat("B_lat", B, ["v", "p", "r", "phi", "psi"], ["delta_a", "delta_r"])
    md += _mat("A_lon (alpha form)", lin.lon_alpha.A, ["u", "alpha", "q", "theta", "h"],
               ["u", "alpha", "q", "theta", "h"])  # fmt: skip
    md += _mat("A_lat (beta form)", lin.lat_beta.A, ["beta", "p", "r", "phi", "psi"],
               ["beta", "p", "r", "phi", "psi"])  # fmt: skip
    md += ["## 4. Modes", "", f"eig(A_lon) = {np.array2string(np.linalg.eigvals(lin.lon.A), precision=4)}", "",
           f"eig(A_lat) = {np.array2string(np.linalg.eigvals(lin.lat.A), precision=4)}", "",
           "Identified from the eigenvectors (see `fwctl.model.modes`); the zero eigenvalues are the altitude and "
           "heading integrators.", "",
           "| mode | eigenvalue | wn [rad/s] | zeta | time constant [s] | period [s] | t_half / t_double [s] | "
           "MIL-F-8785C level |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for m in modes(ac, lin):
        t2 = m.t_half if m.t_half is not None else m.t_double
        lab = "half" if m.t_half is not None else "double"
        md.append(f"| {m.name} | {m.eigenvalue:.4f} | {m.wn:.4f} | {m.zeta:.3f} | "
                  f"{'-' if m.time_constant is None else f'{m.time_constant:.3f}'} | "
                  f"{'-' if m.period is None else f'{m.period:.3f}'} | {t2:.3f} ({lab}) | {m.level} |")  # fmt: skip
    md += ["", "### The modes in the simulator", "",
           "Each mode excited in the nonlinear model from the trim (elevator pulse for the short period and the "
           "phugoid, aileron and rudder doublets for the lateral modes), beside the linear model's prediction for "
           "the same input.", ""]  # fmt: skip
    for name, exc in EXCITATIONS.items():
        resp = excite(model, lin, name)
        title = (f"{name}: {INPUT_NAMES[exc.channel]} {'doublet' if exc.doublet else 'pulse'} "
                 f"{math.degrees(exc.amplitude):.1f} deg")  # fmt: skip
        save_figure(plot_mode_response(resp, title), out / "figures" / f"mode_{name}.png")
        idx = {"short_period": X.Q, "phugoid": X.U, "roll": X.P, "dutch_roll": X.R, "spiral": X.PHI}[name]
        peak = float(np.max(np.abs(resp.dx_nonlinear[:, idx])))
        err = float(np.max(np.abs(resp.dx_nonlinear[:, idx] - resp.dx_linear[:, idx])))
        md += [f"**{name}**: max |nonlinear - linear| in {STATE_NAMES[idx]} is {100 * err / peak:.1f} % of its peak.",
               "", f"![{name}](figures/mode_{name}.png)", ""]  # fmt: skip
    path = out / "seed_project.md"
    path.write_text("\n".join(md))
    return path
