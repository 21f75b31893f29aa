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
from typing import Any

import casadi as ca
import numpy as np

from fwctl.design.nmpc_problem import NP, PREP_OUTPUTS, prep_function
from fwctl.design.registry import make_controller
from fwctl.export.c_source import renamed
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.scenario import standard_scenario


def prep_cse(prob: Any) -> ca.Function:
    """:func:`fwctl.design.nmpc_problem.prep_function` with its stage and terminal functions rebuilt with CasADi's
    common-subexpression elimination (``cse``), the same outputs in the same order."""
    stage, term = (
        ca.Function(f.name(), f.sx_in(), f.call(f.sx_in()), {"cse": True}) for f in (prob.stage_lin, prob.term_lin)
    )
    N = prob.N
    Z, U, P = ca.MX.sym("Z", prob.nz, N + 1), ca.MX.sym("U", prob.nu, N), ca.MX.sym("p", NP)
    F, Ja, Jb, H, g, Gp, soft, Gs = stage.map(N)(Z[:, :N], U, ca.repmat(P, 1, N))
    HN, gN, GpN, softN, GsN = term(Z[:, N], P)
    return ca.Function(
        "nmpc_prep",
        [Z, U, P],
        [H, HN, g, gN, Gp, GpN, soft, softN, Gs, GsN, F, Ja, Jb],
        ["Z", "U", "p"],
        list(PREP_OUTPUTS),
    )


def write(aircraft: str, out: Path, cse: bool = False) -> None:
    """The generated function and its arguments of one aircraft's NMPC, in ``out`` (``cse``: see :func:`prep_cse`)."""
    ac = load_aircraft(aircraft)
    sc = standard_scenario("climbing-turn", ac, seed=5, duration=3.0)
    ctrl = make_controller("nmpc", ac, sc.trim)
    run(sc, ctrl)
    rti = ctrl.solver
    out.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("nmpc_prep.c", {"with_header": True})
    cg.add(prep_cse(rti.prob) if cse else renamed(prep_function(rti.prob, False), "nmpc_prep"))
    cg.generate(str(out) + "/")
    np.concatenate([rti._Z, rti._U, rti._p]).astype("<f8").tofile(out / "inputs.bin")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cse", action="store_true", help="with common-subexpression elimination (not the export's)")
    args = ap.parse_args(argv)
    for aircraft in ("aerosonde", "cessna172"):
        write(aircraft, args.out / aircraft, args.cse)
        print(f"wrote {args.out / aircraft}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
