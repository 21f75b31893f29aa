"""Robustness of the PID, LQR and MPC designs of one aircraft: margins at the design trim, margins of the nominal
designs on the Monte-Carlo perturbation set, and the linear closed loop beside the nonlinear flight of the step
scenarios. Writes a Markdown report with PNG figures.

    python experiments/design_robustness.py [--aircraft aerosonde] [--runs 50] [--seed 0] [--out DIR]
"""

import argparse

from fwctl.reports.robustness import write_robustness_report

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="aerosonde")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="default reports/robustness/<aircraft>")
    a = ap.parse_args()
    out = a.out or f"reports/robustness/{a.aircraft}"
    print(f"wrote {write_robustness_report(a.aircraft, out, runs=a.runs, seed=a.seed)}")
