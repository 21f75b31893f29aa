"""Fly PID, LQR and MPC through every standard scenario on both aircraft, on true state and on EKF
estimates, with and without turbulence; write report.md, report.html, the figures and results.json.

    python experiments/compare_controllers.py [--aircraft NAME] [--out DIR]   (same as: fwctl compare)
"""

import sys

from fwctl.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", *sys.argv[1:]]))
