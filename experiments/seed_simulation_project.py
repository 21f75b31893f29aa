"""Seed 002's simulation project (docs/seed-notes.md section 4.13): Aerosonde trim at 17 m/s on a 150 m orbit, TFs,
state-space models, modes and the modes shown in the simulator. Writes a Markdown report with PNG figures.

    python experiments/seed_simulation_project.py [--out reports/seed_project]
"""

import argparse

from fwctl.reports.seed_project import write_seed_project

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="reports/seed_project")
    print(f"wrote {write_seed_project(ap.parse_args().out)}")
