"""Every back-end that fits a classic problem reaches its published optimum; statuses are right."""

import numpy as np
import pytest

import wellposed as wp
from wellposed.studies.classic.reproduce import CASES

MATRIX = [
    pytest.param(name, options, solver, solver_options, tol, id=f"{name}{options or ''}-{solver}")
    for name, options, solvers, tol in CASES
    for solver, solver_options in solvers.items()
]


@pytest.mark.parametrize(("name", "options", "solver", "solver_options", "tol"), MATRIX)
def test_reaches_the_known_optimum(name, options, solver, solver_options, tol):
    problem = wp.build(name, **options)
    result = wp.solve(problem, solver, seed=0, **solver_options)
    reference = problem.reference
    assert result.success, (result.status, result.message, result.violated)
    assert abs(result.objective - reference["objective"]) <= tol * max(
        1.0, abs(reference["objective"])
    )
    x_tol = 1e-2 if solver in ("pso", "scipy") else 1e-4
    np.testing.assert_allclose(
        result.x["x"], reference["x"]["x"], atol=x_tol * max(1.0, np.abs(reference["x"]["x"]).max())
    )


def test_pso_and_ipopt_agree_on_constrained_benchmarks():
    for name in ("classic/g06", "classic/g04", "classic/hs071"):
        problem = wp.build(name)
        swarm = wp.solve(problem, "pso", seed=1, max_iter=1500)
        local = wp.solve(problem, "ipopt", init=swarm)
        assert swarm.feasible and local.success
        assert abs(swarm.objective - local.objective) <= 1e-3 * abs(local.objective)


@pytest.mark.parametrize("solver", ["ipopt", "qp", "pso"])
def test_infeasible_instance_is_reported_infeasible(solver):
    result = wp.solve(wp.build("classic/infeasible"), solver, seed=0)
    assert result.status is wp.Status.INFEASIBLE
    assert not result.success and "reach" in result.violated


def test_slsqp_fails_on_the_infeasible_instance_without_claiming_success():
    # SLSQP has no infeasibility certificate: it stops with a line-search failure.
    result = wp.solve(wp.build("classic/infeasible"), "scipy")
    assert result.status in (wp.Status.INFEASIBLE, wp.Status.ERROR)
    assert not result.success and "reach" in result.violated


@pytest.mark.parametrize("solver", ["ipopt", "qp"])
def test_unbounded_instance_is_reported_unbounded(solver):
    result = wp.solve(wp.build("classic/unbounded"), solver)
    assert result.status is wp.Status.UNBOUNDED and not result.success


def test_iteration_limit_is_a_status_not_a_crash():
    result = wp.solve(wp.build("classic/rosenbrock", dimension=10), "ipopt", max_iter=3)
    assert result.status is wp.Status.ITERATION_LIMIT and result.iterations == 3


def test_a_crashing_back_end_becomes_an_error_status():
    problem = wp.build("classic/hs071")
    result = wp.solve(problem, "ipopt", casadi={"no_such_casadi_option": 1})
    assert result.status is wp.Status.ERROR
    assert "no_such_casadi_option" in result.message


def test_warm_start_from_a_result_needs_fewer_iterations():
    problem = wp.build("classic/hs071")
    cold = wp.solve(problem, "ipopt")
    warm = wp.solve(problem, "ipopt", init=cold, warm_start_init_point="yes")
    assert warm.success and warm.iterations < cold.iterations
    assert abs(warm.objective - cold.objective) < 1e-7


def test_lbfgsb_with_exact_gradients_on_a_bounded_problem():
    result = wp.solve(wp.build("classic/rosenbrock", dimension=10), "scipy", method="L-BFGS-B")
    assert result.success and result.objective < 1e-8
    with pytest.raises(wp.SolverMismatchError, match="bounds only"):
        wp.solve(wp.build("classic/hs071"), "scipy", method="L-BFGS-B")


def test_qp_backend_mistakes_raise_and_clarabel_gives_the_same_answer():
    with pytest.raises(wp.UnknownNameError, match="backend='NO_SUCH_SOLVER'"):
        wp.solve(wp.build("classic/qp"), "qp", backend="NO_SUCH_SOLVER")
    with pytest.raises(wp.DeclarationError, match="eps_abs"):
        wp.solve(wp.build("classic/qp"), "qp", eps_abs=-1.0)
    result = wp.solve(wp.build("classic/qp"), "qp", backend="clarabel")
    assert result.success and abs(result.objective - 1.88) < 1e-7
    assert result.stats["backend"] == "clarabel"
    assert result.stats["attempts"][0]["settings"]["tol_gap_abs"] == 1e-9


def test_qp_falls_back_to_clarabel_when_osqp_stops_short():
    result = wp.solve(wp.build("classic/qp"), "qp", max_iter=1, eps_abs=1e-12, eps_rel=1e-12)
    routes = [attempt["route"] for attempt in result.stats["attempts"]]
    assert routes == ["osqp", "clarabel"] and result.stats["attempts"][0]["code"] != "optimal"
    assert result.success and abs(result.objective - 1.88) < 1e-7
    alone = wp.solve(wp.build("classic/qp"), "qp", max_iter=1, fallback=None)
    assert alone.status is wp.Status.ITERATION_LIMIT


def test_qp_runs_osqp_at_the_tolerances_it_reports():
    loose = wp.solve(wp.build("classic/qp"), "qp", eps_abs=1e-3, eps_rel=1e-3)
    tight = wp.solve(wp.build("classic/qp"), "qp", eps_abs=1e-10, eps_rel=1e-10)
    settings = loose.stats["attempts"][0]["settings"]
    assert settings["eps_abs"] == loose.options["eps_abs"] == 1e-3
    assert tight.iterations > loose.iterations
    assert abs(tight.objective - 1.88) < 1e-8


def _box_projection() -> wp.Problem:
    import casadi as ca

    p = wp.Problem("box_projection")
    x = p.variable("x", 3, lower=0.0, upper=1.0)
    target = p.parameter("target", [0.5, 2.0, -1.0])
    p.minimize(ca.sumsqr(x - target))
    return p


def test_qp_re_solves_with_new_parameters_on_the_same_osqp_workspace():
    p = _box_projection()
    first = wp.solve(p, "qp")
    workspaces = [k for k in p.compiled().cache if k[:2] == ("qp", "osqp")]
    cached = p.compiled().cache[workspaces[0]]
    p.set(target=[-3.0, 0.25, 4.0])
    second = wp.solve(p, "qp")
    assert p.compiled().cache[workspaces[0]] is cached
    assert first.stats["updated"] == ["setup"] and second.stats["updated"] == ["q"]
    assert wp.solve(p, "qp").stats["updated"] == []
    np.testing.assert_allclose(first.x["x"], [0.5, 1.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(second.x["x"], [0.0, 0.25, 1.0], atol=1e-8)


def test_qp_matrices_that_depend_on_parameters_are_updated_in_place():
    """min |J x - v|^2 + 1e-3 |x|^2, -1 <= x <= 1 with J a parameter, against numpy."""
    import casadi as ca

    rng = np.random.default_rng(3)
    p = wp.Problem("differential_ik")
    x = p.variable("x", 4, lower=-1.0, upper=1.0)
    J = p.parameter("J", rng.normal(size=(3, 4)))
    v = p.parameter("v", [0.1, -0.2, 0.05])
    p.minimize(ca.sumsqr(ca.mtimes(J, x) - v) + 1e-3 * ca.sumsqr(x))
    p.subject_to("sum", ca.sum1(x), upper=0.5)
    for attempt in range(3):
        jacobian = rng.normal(size=(3, 4))
        p.set(J=jacobian)
        result = wp.solve(p, "qp")
        assert result.stats["updated"] == (["Px", "q"] if attempt else ["setup"])
        # the optimum of the unconstrained problem, where it is interior
        exact = np.linalg.solve(jacobian.T @ jacobian + 1e-3 * np.eye(4), jacobian.T @ v_value(p))
        if np.all(np.abs(exact) < 1) and exact.sum() < 0.5:
            np.testing.assert_allclose(result.x["x"], exact, atol=1e-6)
        reference = wp.solve(p, "qp", backend="clarabel")
        np.testing.assert_allclose(result.x["x"], reference.x["x"], atol=1e-6)


def test_qp_re_solve_updates_only_the_bounds_that_move_with_a_parameter():
    """min |x|^2 s.t. x0 + x1 >= b with b a parameter: only ``l`` changes, the answer is b/2."""
    import casadi as ca

    p = wp.Problem("halfplane_projection")
    x = p.variable("x", 2, lower=-10.0, upper=10.0)
    b = p.parameter("b", 1.0)
    p.minimize(ca.sumsqr(x))
    p.subject_to("halfplane", x[0] + x[1] - b, lower=0.0)
    assert wp.solve(p, "qp").stats["updated"] == ["setup"]
    for value in (2.0, -1.0, 4.0):
        result = wp.solve(p.set(b=value), "qp")
        assert result.stats["updated"] == ["l"]
        np.testing.assert_allclose(result.x["x"], [max(value, 0) / 2] * 2, atol=1e-7)


def v_value(p: wp.Problem) -> np.ndarray:
    return np.asarray(p.parameter_values()["v"])


def test_back_end_tol_options_reach_the_back_end():
    problem = wp.build("classic/rosenbrock", dimension=10)
    loose = wp.solve(problem, "ipopt", tol=1e-2, tolerance=1e-6)
    tight = wp.solve(problem, "ipopt", tol=1e-12)
    assert loose.iterations < tight.iterations and loose.tolerance == 1e-6
    nested = wp.solve(problem, "ipopt", casadi={"ipopt": {"max_iter": 2}})
    assert nested.status is wp.Status.ITERATION_LIMIT and nested.iterations == 2
    slsqp = wp.solve(problem, "scipy", tol=1e-12)
    assert slsqp.objective < 1e-10


def test_ipopt_option_mistakes_are_errors_naming_the_option():
    problem = wp.build("classic/hs071")
    with pytest.raises(wp.UnknownNameError, match="IPOPT rejects option no_such_option=1"):
        wp.solve(problem, "ipopt", no_such_option=1)
    with pytest.raises(wp.UnknownNameError, match="mu_strategy='bogus'"):
        wp.solve(problem, "ipopt", tol=1e-8, mu_strategy="bogus")
    with pytest.raises(wp.UnknownNameError, match="max_iter='many'"):
        wp.solve(problem, "pso-ipopt", ipopt={"max_iter": "many"})
    with pytest.raises(wp.UnknownNameError, match="solver 'pso' has no option 'swarm'"):
        wp.solve(problem, "pso-ipopt", pso={"swarm": 3})


def test_pso_ipopt_history_marks_its_stages():
    result = wp.solve(wp.build("classic/g06"), "pso-ipopt", seed=0)
    stage = np.array(result.history["stage"])
    assert len(stage) == len(result.history["objective"])
    assert stage[0] == 0 and stage[-1] == 1 and np.all(np.diff(stage) >= 0)
    assert (stage == 0).sum() == result.stats["swarm_iterations"]


def test_ipopt_reports_its_build_time_once():
    problem = wp.build("classic/hs071")
    first = wp.solve(problem, "ipopt")
    second = wp.solve(problem, "ipopt")
    assert first.stats["build_time"] > 0.0 and second.stats["build_time"] == 0.0
