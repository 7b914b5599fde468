"""Global search on the CEC 2006 constrained suite: every global back-end at equal budgets.

Run: ``.venv/bin/python benchmarks/global_search.py [--budgets 12000,40000,500000] [--seeds 25]
[--problems g01,g07] [--solvers pso,de] [--workers 2]``. Prints one JSON document:

* ``rows``: per solver x problem x budget, over the seeds: median, best and worst relative error
  ``|f - f*| / max(1, |f*|)`` of the final point (an infeasible final point counts as error
  inf), feasibility rate, success rate (feasible and error < 1e-4), median evaluations to
  success (from the history: the first generation whose best is feasible and within 1e-4) and
  median wall time;
* ``targets``: at the largest budget, our default swarm feasible on every problem in every seed
  and with median error <= 1e-4 on at least 11 of G01-G13; at every budget, our swarm's median
  error not worse than pymoo's PSO on any problem (strictly, and with medians that are both
  below ``RESOLUTION`` = 1e-12 counted as ties: there both have the optimum to twelve digits
  and the difference is the floating-point rounding of the objective and of the published f*).

Every back-end gets the budget as its evaluation limit (the swarm with 40 particles and no stall
stop; pymoo's algorithms with their default populations; ``pso-ipopt`` gives the swarm the
budget and IPOPT's evaluations come on top). Feasible means the largest violation <= 1e-6 (the
suite's equalities are declared as the report's |h| <= 1e-4 band).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext

import numpy as np

import wellposed as wp
from wellposed.problems.cec2006 import SUITE

SOLVERS = ("pso", "pso-ipopt", "de", "ga", "cmaes", "pymoo-pso")
SUCCESS = 1e-4
TOLERANCE = 1e-6
RESOLUTION = 1e-12
SWARM_SIZE = 40


def budget_options(solver: str, budget: int) -> dict:
    swarm = {
        "swarm_size": SWARM_SIZE,
        "max_iter": budget // SWARM_SIZE,
        "max_evals": budget,
        "stall_iter": budget,
    }
    if solver == "pso":
        return swarm
    if solver == "pso-ipopt":
        return {"pso": swarm}
    return {"max_evals": budget}


def relative_error(objective: float, reference: float) -> float:
    return abs(objective - reference) / max(1.0, abs(reference))


def evaluations_to_success(result: wp.Result, reference: float) -> float:
    history = result.history
    evaluations = history.get("evaluations")
    if not evaluations:
        return math.nan
    for f, v, n in zip(history["objective"], history["violation"], evaluations, strict=False):
        if v <= TOLERANCE and relative_error(f, reference) < SUCCESS:
            return float(n)
    return math.nan


def run_one(task: tuple[str, str, int, int, dict]) -> dict:
    solver, name, budget, seed, extra = task
    problem = wp.build(name)
    started = time.perf_counter()
    options = budget_options(solver, budget) | extra.get(solver, {})
    result = wp.solve(problem, solver, seed=seed, tolerance=TOLERANCE, **options)
    wall = time.perf_counter() - started
    reference = problem.reference["objective"]
    error = relative_error(result.objective, reference) if result.feasible else math.inf
    return {
        "solver": solver,
        "problem": name,
        "budget": budget,
        "seed": seed,
        "error": error,
        "feasible": result.feasible,
        "evaluations": result.evaluations,
        "evaluations_to_success": evaluations_to_success(result, reference),
        "wall_s": wall,
    }


def summarise(runs: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for run in runs:
        groups.setdefault((run["solver"], run["problem"], run["budget"]), []).append(run)
    rows = []
    for (solver, name, budget), group in sorted(groups.items()):
        errors = [r["error"] for r in group]
        to_success = [r["evaluations_to_success"] for r in group if r["error"] < SUCCESS]
        to_success = [n for n in to_success if not math.isnan(n)]
        rows.append(
            {
                "solver": solver,
                "problem": name.split("/")[-1],
                "budget": budget,
                "seeds": len(group),
                "median_error": statistics.median(errors),
                "best_error": min(errors),
                "worst_error": max(errors),
                "feasible_rate": float(np.mean([r["feasible"] for r in group])),
                "success_rate": float(np.mean([e < SUCCESS for e in errors])),
                "median_evaluations_to_success": statistics.median(to_success)
                if to_success
                else None,
                "median_evaluations": statistics.median(r["evaluations"] for r in group),
                "median_wall_s": statistics.median(r["wall_s"] for r in group),
            }
        )
    return rows


def targets(rows: list[dict], budgets: list[int]) -> dict:
    def table(solver: str, budget: int) -> dict[str, dict]:
        return {r["problem"]: r for r in rows if r["solver"] == solver and r["budget"] == budget}

    out: dict = {}
    largest = max(budgets)
    ours = table("pso", largest)
    if ours:
        core = {k: v for k, v in ours.items() if k != "g24"}  # the 13 problems G01-G13
        within = sorted(k for k, v in core.items() if v["median_error"] <= SUCCESS)
        out["largest_budget"] = largest
        out["feasible_every_problem_every_seed"] = all(
            v["feasible_rate"] == 1.0 for v in ours.values()
        )
        out["problems_not_always_feasible"] = sorted(
            k for k, v in ours.items() if v["feasible_rate"] < 1
        )
        out["g01_g13_median_error_within_1e-4"] = f"{len(within)} of {len(core)}"
        out["g01_g13_target_met"] = len(within) >= 11 if len(core) == 13 else None
        out["g01_g13_above_1e-4"] = sorted(set(core) - set(within))
    comparison = []
    for budget in budgets:
        ours, theirs = table("pso", budget), table("pymoo-pso", budget)
        for problem in sorted(set(ours) & set(theirs)):
            mine, other = ours[problem]["median_error"], theirs[problem]["median_error"]
            comparison.append(
                {
                    "problem": problem,
                    "budget": budget,
                    "pso": mine,
                    "pymoo_pso": other,
                    "not_worse": mine <= other,
                    "tie_below_resolution": mine > other and max(mine, other) < RESOLUTION,
                }
            )
    if comparison:
        out["pso_not_worse_than_pymoo_pso_everywhere"] = all(c["not_worse"] for c in comparison)
        out["pso_not_worse_than_pymoo_pso_up_to_resolution"] = all(
            c["not_worse"] or c["tie_below_resolution"] for c in comparison
        )
        out["pso_worse_than_pymoo_pso"] = [c for c in comparison if not c["not_worse"]]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--budgets", default="12000,40000,500000")
    parser.add_argument("--seeds", type=int, default=25)
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed, ...")
    parser.add_argument("--problems", default=",".join(name.split("/")[-1] for name in SUITE))
    parser.add_argument("--solvers", default=",".join(SOLVERS))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--runs", help="also append every run as a JSON line to this file")
    parser.add_argument(
        "--from-runs", help="comma-separated --runs files: summarise them instead of running"
    )
    parser.add_argument(
        "--options",
        default="{}",
        help='JSON {solver: {option: value}}, e.g. \'{"pso": {"topology": "global"}}\'',
    )
    arguments = parser.parse_args()
    budgets = [int(b) for b in arguments.budgets.split(",")]
    problems = [f"classic/{p}" for p in arguments.problems.split(",")]
    solvers = arguments.solvers.split(",")
    extra = json.loads(arguments.options)
    tasks = [
        (solver, name, budget, seed, extra)
        for budget in budgets
        for name in problems
        for seed in range(arguments.first_seed, arguments.first_seed + arguments.seeds)
        for solver in solvers  # interleaved, so the back-ends share the machine's load
    ]
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    started = time.perf_counter()
    runs = []
    if arguments.from_runs:
        tasks = []
        for path in arguments.from_runs.split(","):
            with open(path) as stream:
                runs += [json.loads(line, parse_constant=float) for line in stream]
        for run in runs:
            # 'inf' (infeasible) and 'nan' (no success) were written as text
            run["error"] = float(run["error"])
            run["evaluations_to_success"] = float(run["evaluations_to_success"])
        budgets = sorted({run["budget"] for run in runs})
        problems = sorted({run["problem"] for run in runs})
        solvers = sorted({run["solver"] for run in runs})
    with ProcessPoolExecutor(arguments.workers) if arguments.workers > 1 else nullcontext() as pool:
        for run in pool.map(run_one, tasks, chunksize=4) if pool else map(run_one, tasks):
            runs.append(run)
            if arguments.runs:  # a long run can be read while it goes
                with open(arguments.runs, "a") as stream:
                    stream.write(json.dumps(finite_or_text(run)) + "\n")
    rows = summarise(runs)
    report = {
        "command": {
            "budgets": budgets,
            "seeds": sorted({run["seed"] for run in runs}),
            "problems": [p.split("/")[-1] for p in problems],
            "solvers": solvers,
            "options": extra,
        },
        "rows": rows,
        "targets": targets(rows, budgets),
        "total_wall_s": time.perf_counter() - started,
    }
    print(json.dumps(finite_or_text(report), indent=1))


def finite_or_text(value):
    """Strict JSON: infinite errors (infeasible runs) as the string 'inf'."""
    if isinstance(value, dict):
        return {k: finite_or_text(v) for k, v in value.items()}
    if isinstance(value, list):
        return [finite_or_text(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


if __name__ == "__main__":
    main()
