"""The reduced (batched, implicit solves) and lifted (extra variables) forms agree."""

import casadi as ca
import numpy as np

import wellposed as wp


def implicit_problem() -> wp.Problem:
    p = wp.Problem("implicit")
    x = p.variable("x", 2, lower=0.5, upper=3.0)
    blocks = [ca.vertcat(ca.horzcat(x[0], 0.1 * k), ca.horzcat(0.2, x[1] + k)) for k in range(4)]
    rhs = [ca.vertcat(1.0, k + 1.0) for k in range(4)]
    forces = p.linear_solve("forces", blocks, rhs)
    p.minimize(ca.sumsqr(forces) + 0.1 * ca.sumsqr(x))
    p.subject_to("force_limit", forces, upper=1.5)
    return p


def test_reduced_and_lifted_forms_give_the_same_values():
    p = implicit_problem()
    compiled = p.compiled()
    rng = np.random.default_rng(0)
    X = compiled.lower + rng.random((7, compiled.nx)) * (compiled.upper - compiled.lower)
    reduced = compiled.evaluate(X)
    nlp = compiled.lifted()
    lifted = ca.Function("lifted", [nlp.x, nlp.p], [nlp.f, nlp.g])
    for row, f_reduced, g_reduced in zip(X, reduced.objective, reduced.constraints, strict=True):
        f, g = lifted(compiled.lift(row), compiled.parameter_vector())
        g = np.asarray(g).ravel()
        assert abs(float(f) - f_reduced) < 1e-12
        np.testing.assert_allclose(g[: compiled.ng], g_reduced, atol=1e-12)
        np.testing.assert_allclose(g[compiled.ng :], 0.0, atol=1e-12)  # definitions hold


def test_implicit_solution_matches_numpy_per_block():
    p = implicit_problem()
    compiled = p.compiled()
    x = np.array([1.3, 0.7])
    forces = compiled.value(p.linear_solves["forces"].symbol, x)
    for k in range(4):
        A = np.array([[x[0], 0.1 * k], [0.2, x[1] + k]])
        np.testing.assert_allclose(forces[:, k], np.linalg.solve(A, [1.0, k + 1.0]), atol=1e-12)


def test_every_back_end_agrees_on_the_implicit_problem():
    p = implicit_problem()
    ipopt = wp.solve(p, "ipopt")
    swarm = wp.solve(p, "pso", seed=0)
    slsqp = wp.solve(p, "scipy")
    assert ipopt.success and swarm.success and slsqp.success
    assert abs(swarm.objective - ipopt.objective) < 1e-5
    assert abs(slsqp.objective - ipopt.objective) < 1e-7


def test_singular_blocks_become_infeasible_not_nan():
    p = wp.Problem("singular")
    x = p.variable("x", lower=-1.0, upper=1.0)
    z = p.linear_solve("z", [ca.reshape(x, 1, 1)], [ca.DM(1.0)])
    p.minimize(z[0] ** 2)
    evaluation = p.compiled().evaluate(np.array([[0.0], [0.5]]))
    assert evaluation.objective[0] == np.inf and evaluation.objective[1] == 4.0


def test_black_box_constraints_are_evaluated_per_point_or_vectorised():
    p = wp.Problem("black")
    p.variable("x", 2, lower=-2, upper=2)
    p.minimize(lambda x: float(np.sum((x - 1) ** 2)))
    p.subject_to("disk", lambda x: np.sum(x**2, axis=1), upper=1.0, vectorized=True)
    X = np.array([[0.0, 0.0], [1.0, 1.0]])
    evaluation = p.compiled().evaluate(X)
    np.testing.assert_allclose(evaluation.objective, [2.0, 0.0])
    np.testing.assert_allclose(evaluation.constraint_violation[:, 0], [0.0, 1.0])
    result = wp.solve(p, "pso", seed=3)
    np.testing.assert_allclose(result.x["x"], [np.sqrt(0.5)] * 2, atol=2e-3)


def minimax_line() -> wp.Problem:
    """Chebyshev fit of a line to (0, 0), (1, 1), (2, 0): the best peak error is 0.5."""
    p = wp.Problem("minimax_line")
    c = p.variable("c", 2, lower=-2.0, upper=2.0)
    xs, ys = np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0])
    residual = c[0] + c[1] * ca.DM(xs) - ca.DM(ys)
    peak = p.epigraph("peak_error", ca.vertcat(residual, -residual))
    p.minimize(peak)
    return p


def test_epigraph_is_a_variable_for_ipopt_and_an_exact_maximum_for_the_swarm():
    p = minimax_line()
    compiled = p.compiled()
    assert compiled.nx == 2 and compiled.nz == 1  # the swarm searches (c0, c1) only
    ipopt = wp.solve(p, "ipopt")
    swarm = wp.solve(p, "pso", seed=0)
    for result in (ipopt, swarm):
        assert result.success
        np.testing.assert_allclose(result.objective, 0.5, atol=1e-6)
        np.testing.assert_allclose(result.x["c"], [0.5, 0.0], atol=1e-4)
    evaluation = compiled.evaluate(np.array([[0.0, 0.0], [1.0, -1.0]]))
    np.testing.assert_allclose(evaluation.objective, [1.0, 1.0])  # max |residual|


def test_positive_part_counts_only_the_positive_side():
    p = wp.Problem("kink")
    x = p.variable("x", lower=-5.0, upper=5.0, init=4.0)
    excess = p.positive_part("excess", x - 1.0)
    p.minimize(0.5 * (x - 3.0) ** 2 + 4.0 * excess[0])
    for solver in ("ipopt", "pso", "scipy"):
        result = wp.solve(p, solver, seed=0)
        assert result.success, solver
        assert abs(result.x["x"] - 1.0) < 1e-4 and abs(result.objective - 2.0) < 1e-6, solver


def test_lifted_start_is_tight_and_matches_the_reduced_form():
    p = wp.Problem("peak_force")
    x = p.variable("x", 2, lower=0.5, upper=3.0)
    forces = p.linear_solve(
        "forces",
        [ca.vertcat(ca.horzcat(x[0], 0.1), ca.horzcat(0.2, x[1]))] * 3,
        [ca.DM([1.0, float(k)]) for k in range(3)],
    )
    peak = p.epigraph("peak", ca.vertcat(ca.vec(forces), -ca.vec(forces)))
    p.minimize(peak + 0.01 * ca.sumsqr(x))
    compiled = p.compiled()
    nlp = compiled.lifted()
    lifted = ca.Function("lifted", [nlp.x, nlp.p], [nlp.f, nlp.g])
    point = np.array([1.2, 0.8])
    f, g = lifted(compiled.lift(point), compiled.parameter_vector())
    assert abs(float(f) - compiled.evaluate(point[None, :]).objective[0]) < 1e-12
    rows = np.array([name == "peak:epigraph" for name in nlp.row_names])
    assert np.max(np.asarray(g).ravel()[rows]) == 0.0  # the start sits on the envelope
    ipopt, swarm = wp.solve(p, "ipopt"), wp.solve(p, "pso", seed=1)
    assert ipopt.success and abs(swarm.objective - ipopt.objective) < 1e-5


def test_lifted_form_is_built_once_per_declaration():
    p = implicit_problem()
    nlp = p.compiled().lifted()
    assert p.compiled().lifted() is nlp
    wp.solve(p, "scipy")
    assert p.compiled().lifted() is nlp  # the back-ends share it
    p.subject_to("sum", p.variables["x"].symbol[0] + p.variables["x"].symbol[1], upper=5.0)
    assert p.compiled().lifted() is not nlp and p.compiled().lifted().g.numel() == nlp.g.numel() + 1
