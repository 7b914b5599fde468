"""Declaration checks: every mistake is caught at declaration time with an error naming it."""

import casadi as ca
import numpy as np
import pytest

import wellposed as wp
from wellposed.errors import DeclarationError, SolverMismatchError, UnknownNameError


def small_problem() -> wp.Problem:
    p = wp.Problem("small")
    x = p.variable("x", 2, lower=-1, upper=1)
    mu = p.parameter("mu", 0.5)
    p.minimize(mu * ca.sumsqr(x))
    p.subject_to("line", x[0] + x[1], lower=0.5)
    return p


def test_duplicate_names_are_refused():
    p = small_problem()
    with pytest.raises(DeclarationError, match="'x' is already used"):
        p.variable("x")
    with pytest.raises(DeclarationError, match="'mu' is already used"):
        p.variable("mu")
    with pytest.raises(DeclarationError, match="constraint name 'line'"):
        p.subject_to("line", p.variables["x"].symbol[0], upper=1)


def test_bound_shape_mismatch_names_the_variable():
    p = wp.Problem("shapes")
    with pytest.raises(DeclarationError, match=r"'x': lower has shape \(3,\)"):
        p.variable("x", 2, lower=[0, 0, 0])
    x = p.variable("y", (2, 3))
    with pytest.raises(DeclarationError, match="'rows': upper has shape"):
        p.subject_to("rows", x, upper=np.ones(5))


def test_lower_above_upper_and_nan_bounds():
    p = wp.Problem("bounds")
    with pytest.raises(DeclarationError, match="lower bound 2 exceeds upper bound 1 at element 1"):
        p.variable("x", 2, lower=[0, 2], upper=1)
    with pytest.raises(DeclarationError, match="'y': upper is NaN at element 0"):
        p.variable("y", upper=float("nan"))
    x = p.variable("z", 2)
    with pytest.raises(DeclarationError, match="'c': lower bound 3 exceeds"):
        p.subject_to("c", x, lower=3, upper=2)
    with pytest.raises(DeclarationError, match="no finite bound"):
        p.subject_to("free", x)


def test_init_outside_bounds_is_refused():
    p = wp.Problem("init")
    with pytest.raises(DeclarationError, match="'x': init 5 lies outside"):
        p.variable("x", lower=0, upper=1, init=5)


def test_unknown_parameter_in_set_lists_the_known_ones():
    p = small_problem()
    with pytest.raises(UnknownNameError, match="no parameter 'nu' \\(parameters: mu\\)"):
        p.set(nu=1.0)
    with pytest.raises(DeclarationError, match="'mu': value has shape"):
        p.set(mu=[1.0, 2.0])


def test_foreign_symbols_and_non_scalar_objectives_are_refused():
    p = small_problem()
    stranger = ca.SX.sym("stranger")
    with pytest.raises(DeclarationError, match="does not declare: stranger"):
        p.subject_to("bad", stranger + 1, upper=0)
    fresh = wp.Problem("fresh")
    x = fresh.variable("x", 2)
    with pytest.raises(DeclarationError, match="must be scalar"):
        fresh.minimize(x)
    with pytest.raises(DeclarationError, match="MX expression in a problem declared with"):
        fresh.minimize(ca.MX.sym("m"))
    with pytest.raises(DeclarationError, match="SX expression in a problem declared with"):
        wp.Problem("matrix", symbolics="mx").minimize(ca.SX.sym("s"))
    with pytest.raises(DeclarationError, match="symbolics must be 'sx' or 'mx'"):
        wp.Problem("typo", symbolics="MX ")


def test_pso_refuses_infinite_bounds_naming_the_variable():
    p = wp.Problem("open")
    x = p.variable("free_x", lower=0)
    p.minimize(x**2)
    with pytest.raises(SolverMismatchError, match="variable 'free_x'"):
        wp.solve(p, "pso")


def test_derivative_back_ends_refuse_black_boxes():
    p = wp.build("classic/rosenbrock_blackbox")
    for solver in ("ipopt", "qp", "pso-ipopt"):
        with pytest.raises(SolverMismatchError, match="black-box"):
            wp.solve(p, solver)
    with pytest.raises(SolverMismatchError, match="black-box"):
        wp.solve(p, "scipy", method="SLSQP")


def test_unknown_solver_and_option_are_named():
    p = small_problem()
    with pytest.raises(UnknownNameError, match="unknown solver 'cplex'"):
        wp.solve(p, "cplex")
    with pytest.raises(UnknownNameError, match="solver 'pso' has no option 'swarm'"):
        wp.solve(p, "pso", swarm=10)


def test_qp_refuses_nonlinear_constraints_and_nonconvex_objectives():
    p = wp.Problem("curved")
    x = p.variable("x", 2, lower=-1, upper=1)
    p.minimize(ca.sumsqr(x))
    p.subject_to("product", x[0] * x[1], lower=0.1)
    with pytest.raises(SolverMismatchError, match="constraint 'product' is nonlinear"):
        wp.solve(p, "qp")
    p = wp.Problem("saddle")
    x = p.variable("x", 2, lower=-1, upper=1)
    p.minimize(x[0] ** 2 - x[1] ** 2)
    with pytest.raises(SolverMismatchError, match="convex"):
        wp.solve(p, "qp")


def test_set_changes_the_answer_without_rebuilding():
    p = wp.build("classic/circle_projection")
    first = wp.solve(p, "ipopt")
    compiled = p.compiled()
    p.set(target=[0.5, 3.0])
    second = wp.solve(p, "ipopt", init=first)
    assert p.compiled() is compiled  # the compiled form (and IPOPT) were reused
    np.testing.assert_allclose(first.x["x"], np.array([2.0, 1.0]) / np.sqrt(5), atol=1e-7)
    np.testing.assert_allclose(second.x["x"], np.array([0.5, 3.0]) / np.hypot(0.5, 3), atol=1e-7)
    assert second.parameters["target"].tolist() == [0.5, 3.0]


def test_matrix_variables_are_column_major_and_round_trip():
    p = wp.Problem("matrix")
    m = p.variable("m", (2, 3), lower=-10, upper=10)
    target = np.arange(6.0).reshape(2, 3)
    p.minimize(ca.sumsqr(m - ca.DM(target)))
    result = wp.solve(p, "ipopt")
    np.testing.assert_allclose(result.x["m"], target, atol=1e-8)
    compiled = p.compiled()
    np.testing.assert_array_equal(compiled.unpack(compiled.pack({"m": target}))["m"], target)


# ---------------------------------------------------------------------- a new user's habits
@pytest.mark.parametrize("symbolics", ["sx", "mx"])
def test_a_comparison_is_a_constraint_with_its_bound(symbolics):
    p = wp.Problem("habits", symbolics=symbolics)
    x = p.variable("x", 2, lower=-3, upper=3)
    p.minimize(ca.sumsqr(x))
    p.subject_to("at_least", x[0] + x[1] >= 1)  # CasADi stores it as 1 <= x0 + x1
    p.subject_to("at_most", x[0] <= 2)
    p.subject_to("gap", x[1] - x[0] == 0.2)
    p.subject_to("between", x[0] <= x[1])  # neither side constant: x1 - x0 >= 0
    bounds = {name: (c.lower.tolist(), c.upper.tolist()) for name, c in p.constraints.items()}
    assert bounds == {
        "at_least": ([1.0], [np.inf]),
        "at_most": ([-np.inf], [2.0]),
        "gap": ([0.2], [0.2]),
        "between": ([0.0], [np.inf]),
    }
    for solver in ("ipopt", "scipy", "qp"):
        result = wp.solve(p, solver)
        assert result.success
        np.testing.assert_allclose(result.x["x"], [0.4, 0.6], atol=1e-6)


def test_a_comparison_with_bounds_or_strict_or_mixed_is_refused():
    p = wp.Problem("refused")
    x = p.variable("x", 2, lower=-3, upper=3)
    with pytest.raises(DeclarationError, match="is a comparison and also has lower=/upper="):
        p.subject_to("c", x[0] + x[1] >= 1, upper=0)
    with pytest.raises(DeclarationError, match="strict comparison"):
        p.subject_to("c", x[0] > 1)
    with pytest.raises(DeclarationError, match="mixes comparisons and plain"):
        p.subject_to("c", ca.vertcat(x[0] >= 1, x[1]), upper=5)


def test_a_second_minimize_is_an_error():
    p = small_problem()
    with pytest.raises(DeclarationError, match="already has an objective"):
        p.minimize(ca.sumsqr(p.variables["x"].symbol))


def test_a_parameter_as_a_bound_moves_into_the_constraint():
    p = wp.Problem("parametric_bound")
    x = p.variable("x", 2, lower=-3, upper=3)
    limit = p.parameter("limit", 0.5)
    p.minimize(ca.sumsqr(x - 2))
    p.subject_to("cap", x, upper=limit)
    for value in (0.5, -1.0):
        p.set(limit=value)
        for solver in ("ipopt", "qp"):
            np.testing.assert_allclose(wp.solve(p, solver).x["x"], [value, value], atol=1e-6)
    with pytest.raises(DeclarationError, match="needs the other side open"):
        p.subject_to("both", x[0], lower=-limit, upper=limit)
    with pytest.raises(DeclarationError, match="depend on parameters only"):
        p.subject_to("moving", x[0], upper=x[1])
    with pytest.raises(DeclarationError, match="is a CasADi expression"):
        p.variable("y", lower=limit)


def test_a_parameter_value_that_is_not_a_number_is_named():
    p = small_problem()
    with pytest.raises(DeclarationError, match="'mu': value 'notanumber' is not a number"):
        p.set(mu="notanumber")


def test_a_non_finite_parameter_value_is_named_and_a_huge_finite_one_kept():
    p = wp.Problem("matrix_parameter")
    x = p.variable("x", 2)
    p.parameter("J", np.eye(2))
    p.minimize(ca.sumsqr(x))
    for bad in (np.nan, np.inf, -np.inf):
        value = np.eye(2)
        value[1, 0] = bad
        with pytest.raises(DeclarationError, match="parameter 'J': value must be finite"):
            p.set(J=value)
        with pytest.raises(DeclarationError, match=r"'J': value (must be finite|is NaN at)"):
            p.set(J=value.tolist())  # the general path too
    huge = np.full((2, 2), 1e200)  # its squares overflow: the cheap test must not refuse it
    with pytest.warns(RuntimeWarning, match="overflow"):
        np.testing.assert_array_equal(p.set(J=huge).parameter_values()["J"], huge)
    np.testing.assert_array_equal(p.set(J=np.eye(2, dtype=int)).parameter_values()["J"], np.eye(2))
