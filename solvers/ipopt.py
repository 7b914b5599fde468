"""IPOPT through CasADi's ``nlpsol``: exact first and second derivatives from the declaration.

Implicit quantities are lifted (extra variables with their defining equations as equalities),
which keeps the graph sparse. The built solver is cached on the compiled problem, so changing
parameters with ``Problem.set`` re-solves without rebuilding. Options are passed through to
IPOPT (``max_iter=200``, ``tol=1e-10``...); CasADi-level options go in ``casadi={...}``.
A Result given as ``init`` warm-starts the primal point and, when it carries them, the
multipliers. IPOPT is not thread-safe: run parallel solves in processes.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from wellposed.errors import UnknownNameError
from wellposed.solvers.base import Backend, Outcome, register_solver
from wellposed.solvers.result import Status

_CHECKED_OPTIONS: set[str] = set()  # option sets already known to be valid


@contextlib.contextmanager
def _quiet_stdout():
    """Silence IPOPT's own printing (C-level stdout) while options are probed."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            with contextlib.redirect_stdout(io.StringIO()):
                yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _probe(ipopt_options: dict[str, Any]) -> str | None:
    """None when IPOPT accepts the options, else CasADi's complaint."""
    x = ca.SX.sym("x")
    try:
        with _quiet_stdout():
            ca.nlpsol(
                "probe", "ipopt", {"x": x, "f": x**2}, {"print_time": False, "ipopt": ipopt_options}
            )
    except RuntimeError as error:
        return str(error).strip().splitlines()[-1]
    return None


def check_ipopt_options(ipopt_options: dict[str, Any]) -> None:
    """Raise a clear error naming the option IPOPT rejects (unknown name, wrong type or value)."""
    key = json.dumps(ipopt_options, sort_keys=True, default=str)
    if key in _CHECKED_OPTIONS:
        return
    if _probe(ipopt_options) is not None:
        for name, value in ipopt_options.items():
            complaint = _probe({name: value})
            if complaint is not None:
                raise UnknownNameError(
                    f"IPOPT rejects option {name}={value!r}: {complaint.split(': ', 1)[-1]}"
                )
    _CHECKED_OPTIONS.add(key)


# constr_viol_tol well below the 1e-6 the Result checks, so "optimal" is also "feasible".
DEFAULTS = {"print_level": 0, "sb": "yes", "max_iter": 3000, "constr_viol_tol": 1e-8}
MULTIPLIER_LIMIT = 20_000  # multipliers are kept in the Result for warm starts up to this size


@register_solver
class Ipopt(Backend):
    name = "ipopt"
    OPTIONS = None  # passed through to IPOPT, which rejects what it does not know
    needs_derivatives = True
    STATUS_MAP: ClassVar[dict[str, Status]] = {
        "Solve_Succeeded": Status.OPTIMAL,
        "Solved_To_Acceptable_Level": Status.FEASIBLE,  # KKT only to the acceptable_* tolerances
        "Feasible_Point_Found": Status.FEASIBLE,
        "Infeasible_Problem_Detected": Status.INFEASIBLE,
        "Diverging_Iterates": Status.UNBOUNDED,
        "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
        "Maximum_CpuTime_Exceeded": Status.ITERATION_LIMIT,
        "Maximum_WallTime_Exceeded": Status.ITERATION_LIMIT,
        "Search_Direction_Becomes_Too_Small": Status.ERROR,
        "Restoration_Failed": Status.ERROR,
        "Error_In_Step_Computation": Status.ERROR,
        "Invalid_Number_Detected": Status.ERROR,
        "User_Requested_Stop": Status.ERROR,
        "Not_Enough_Degrees_Of_Freedom": Status.ERROR,
        "Invalid_Problem_Definition": Status.ERROR,
        "Invalid_Option": Status.ERROR,
        "Insufficient_Memory": Status.ERROR,
        "Internal_Error": Status.ERROR,
        "Unrecoverable_Exception": Status.ERROR,
        "NonIpopt_Exception_Thrown": Status.ERROR,
    }

    def resolve_options(self, options):
        # precedence: IPOPT options given directly > casadi={"ipopt": {...}} > our defaults
        casadi_options = dict(options.get("casadi", {}))
        nested = casadi_options.pop("ipopt", {})
        direct = {k: v for k, v in options.items() if k != "casadi"}
        return {**DEFAULTS, **nested, **direct, "casadi": casadi_options}

    def check(self, problem, compiled, options) -> None:
        super().check(problem, compiled, options)
        check_ipopt_options({k: v for k, v in options.items() if k != "casadi"})

    def _solver(self, compiled, options: dict[str, Any]):
        key = ("ipopt", json.dumps(options, sort_keys=True, default=str))
        self.build_time = 0.0
        if key not in compiled.cache:
            started = time.perf_counter()
            ipopt_options = {k: v for k, v in options.items() if k != "casadi"}
            casadi_options = {"print_time": False, "record_time": True, **options["casadi"]}
            casadi_options["ipopt"] = ipopt_options
            solver = ca.nlpsol("ipopt", "ipopt", compiled.lifted().as_dict(), casadi_options)
            compiled.cache[key] = solver
            self.build_time = time.perf_counter() - started
        return compiled.cache[key]

    def run(self, problem, compiled, x0, seed, options, init) -> Outcome:
        solver, nlp = self._solver(compiled, options), compiled.lifted()
        arguments = {
            "x0": compiled.lift(x0),
            "p": compiled.parameter_vector(),
            "lbx": nlp.lbx,
            "ubx": nlp.ubx,
            "lbg": nlp.lbg,
            "ubg": nlp.ubg,
        }
        multipliers = (init.stats.get("multipliers") if init is not None else None) or {}
        if (
            len(multipliers.get("lam_g", [])) == nlp.g.numel()
            and len(multipliers.get("lam_x", [])) == nlp.x.numel()
        ):
            arguments["lam_g0"] = np.asarray(multipliers["lam_g"])
            arguments["lam_x0"] = np.asarray(multipliers["lam_x"])
        solution = solver(**arguments)
        stats = solver.stats()
        x_full = np.asarray(solution["x"], dtype=float).ravel()
        # IPOPT relaxes bounds by bound_relax_factor; project back onto the declared box.
        x = np.clip(x_full[: nlp.n_original], compiled.lower, compiled.upper)
        iterations = stats.get("iterations", {})
        history = {
            "objective": [float(v) for v in iterations.get("obj", [])],
            "violation": [float(v) for v in iterations.get("inf_pr", [])],
        }
        evaluations = sum(int(v) for k, v in stats.items() if k.startswith("n_call_nlp"))
        raw = {
            k: v for k, v in stats.items() if not isinstance(v, dict) and not k.startswith("t_proc")
        }
        raw["build_time"] = self.build_time  # CasADi derivatives + IPOPT set-up; 0 when cached
        if x_full.size + nlp.g.numel() <= MULTIPLIER_LIMIT:
            raw["multipliers"] = {
                "lam_x": np.asarray(solution["lam_x"]).ravel().tolist(),
                "lam_g": np.asarray(solution["lam_g"]).ravel().tolist(),
            }
        return Outcome(
            x=x,
            code=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", 0)),
            evaluations=evaluations,
            history=history,
            stats=raw,
            message=str(stats.get("return_status", "")),
        )
