"""The fixed-wing-gym benchmark for every controller: table and figure (the comparison report's section).

Run: python experiments/gym_benchmark.py [--out reports/gym] [--controllers gym-pid,pid,lqr,mpc]
"""

import argparse
from pathlib import Path

from fwctl.gym.controllers import GYM_CONTROLLERS
from fwctl.reports.gym import gym_section

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="reports/gym")
    ap.add_argument("--controllers", default=",".join(GYM_CONTROLLERS))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = gym_section(out, tuple(c for c in a.controllers.split(",") if c))
    (out / "gym.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
