"""Generate the NMPC's linearization as C (as ``fwctl export`` does) with its inputs at a closed-loop state, for
``lin_bench.c``.

For each aircraft: the registry's NMPC flies 3 s of the climbing turn; its preparation function
(:func:`fwctl.design.nmpc_problem.prep_function`, uncompiled, named ``nmpc_prep``) is written by
``casadi.CodeGenerator`` to ``OUT/<aircraft>/nmpc_prep.[ch]`` and its current arguments (the shifted trajectory and
the stage parameters) to ``OUT/<aircraft>/inputs.bin`` (float64).

Usage::

    PYTHONPATH=. python experiments/nmpc_qp_probe/linearization.py --out experiments/nmpc_qp_probe/build/lin
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

from fwctl.design.nmpc_problem import prep_function
from fwctl.design.registry import make_controller
from fwctl.export.c_source import renamed
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.scenario import standard_scenario


def write(aircraft: str, out: Path) -> None:
    """The generated function and its arguments of one aircraft's NMPC, in ``out``."""
    ac = load_aircraft(aircraft)
    sc = standard_scenario("climbing-turn", ac, seed=5, duration=3.0)
    ctrl = make_controller("nmpc", ac, sc.trim)
    run(sc, ctrl)
    rti = ctrl.solver
    out.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("nmpc_prep.c", {"with_header": True})
    cg.add(renamed(prep_function(rti.prob, False), "nmpc_prep"))
    cg.generate(str(out) + "/")
    np.concatenate([rti._Z, rti._U, rti._p]).astype("<f8").tofile(out / "inputs.bin")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for aircraft in ("aerosonde", "cessna172"):
        write(aircraft, args.out / aircraft)
        print(f"wrote {args.out / aircraft}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
