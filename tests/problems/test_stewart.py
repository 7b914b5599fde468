"""The Stewart planning problems: declarations match the model, every back-end solves them,
bad input is named."""

import numpy as np
import pytest
from scipy.optimize import brentq

import wellposed as wp
from wellposed.errors import DeclarationError, UnknownNameError
from wellposed.models.stewart import StewartModel
from wellposed.models.stewart.profile import motion_profile
from wellposed.problems.stewart import (
    Move,
    energy_term,
    layout_of,
    reference_move,
    where_violated,
)

# the small task (4.5 cm, orientation held): 3 free points, 6 knot intervals, 4 samples each
SMALL = {"control_points": 3, "samples": 25, "task": "small"}
MECHANICAL = {"energy_form": "dissipated"}


def test_problems_are_registered_with_their_options():
    names = wp.registered()
    for name in ("stewart/min_force", "stewart/time", "stewart/energy", "stewart/mixed"):
        assert name in names
    assert names["stewart/min_force"].options()["orientation"] == "prescribed"
    mixed = wp.build("stewart/mixed", **SMALL)
    assert set(mixed.parameters) == {"mu", "lam"}
    mixed.set(mu=0.3)
    assert mixed.parameter_values()["mu"] == 0.3
    varied = wp.build("stewart/min_force", orientation="varied", **SMALL)
    assert varied.variables["control_points"].shape == (3, 6)
    assert wp.build("stewart/time", **SMALL).variables["control_points"].shape == (3, 3)


def test_declared_constraints_equal_the_model_along_the_path():
    """The swarm's reduced form evaluates exactly the model's numbers at the grid samples."""
    problem = wp.build("stewart/time", **SMALL)
    compiled = problem.compiled()
    rng = np.random.default_rng(0)
    x = compiled.init + rng.normal(0, 0.003, compiled.nx)
    x[compiled.variable_slices["travel_time"]] = 1.7
    values = compiled.evaluate(x[None, :]).constraints[0]
    layout = layout_of(problem)
    motion = layout.motion(compiled.unpack(x))
    samples = motion.sample(times=layout.tau * motion.travel_time)
    model = layout.model
    expected = {
        "force": model.forces(samples.poses, samples.rates, samples.accels),
        "leg_speed": model.leg_speeds(samples.poses, samples.rates),
        "leg_length": model.leg_lengths(samples.poses),
        "singularity": model.jacobian_det(samples.poses)[:, None] / layout.home_det,
    }
    for name, want in expected.items():
        got = values[compiled.constraint_slices[name]].reshape(want.shape[::-1], order="F").T
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_grid_holds_every_knot():
    problem = wp.build("stewart/time", control_points=4, samples=20)
    layout = layout_of(problem)
    knots = np.unique(layout.basis.knots)
    assert all(np.isclose(layout.tau, k).any() for k in knots)
    assert layout.samples == len(layout.tau) >= 20


def test_lifted_and_reduced_forms_agree():
    problem = wp.build("stewart/energy", **MECHANICAL, **SMALL)
    compiled = problem.compiled()
    nlp = compiled.lifted()
    import casadi as ca

    f = ca.Function("f", [nlp.x, nlp.p], [nlp.f, nlp.g])
    x = compiled.init
    objective, g = f(compiled.lift(x), compiled.parameter_vector())
    evaluation = compiled.evaluate(x[None, :])
    assert float(objective) == pytest.approx(float(evaluation.objective[0]), rel=1e-10)
    np.testing.assert_allclose(np.asarray(g).ravel()[: compiled.ng], evaluation.constraints[0],
                               rtol=1e-9, atol=1e-9)  # fmt: skip
    g = np.asarray(g).ravel()
    names = np.array(nlp.row_names)
    assert np.abs(g[names == "forces:definition"]).max() < 1e-9  # the solve holds J^T f = w
    envelope = g[names == "negative_power:epigraph"].reshape(2, -1)  # (max(-p, 0) columns)
    assert envelope.max() <= 0.0 and np.all(envelope.max(axis=0) == 0.0)  # tight start


def _grid_profile(problem, x):
    """The layout and the motion of ``x`` evaluated by numpy at the optimisation grid."""
    layout = layout_of(problem)
    motion = layout.motion(x)
    samples = motion.sample(times=layout.tau * motion.travel_time)
    return layout, motion_profile(layout.model, samples)


def _trapezoid(values, times):
    return float(np.trapezoid(values, times, axis=0).sum())


def test_energy_is_the_exact_positive_power_on_the_grid():
    """Both energy forms equal numpy's recomputation on the grid to rounding (no smoothing
    charge), and numpy's max(p, 0) energy on a fine sampling to quadrature accuracy."""
    rng = np.random.default_rng(2)
    for form in ("positive", "dissipated"):
        problem = wp.build("stewart/energy", energy_form=form, **SMALL)
        compiled = problem.compiled()
        x = compiled.init + rng.normal(0, 0.004, compiled.nx)
        x[compiled.variable_slices["travel_time"]] = 1.3
        point = compiled.unpack(x)
        layout, grid = _grid_profile(problem, point)
        power, times = grid.power, grid.times
        if form == "positive":
            expected = _trapezoid(np.maximum(power, 0.0), times)
        else:
            model, move = layout.model, layout.move
            rise = model.potential_energy(move.end) - model.potential_energy(move.start)
            expected = rise + _trapezoid(np.maximum(-power, 0.0), times)
        objective = compiled.evaluate(x[None, :]).objective[0]
        assert objective == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert energy_term(problem, point) == pytest.approx(objective, rel=1e-12)
        assert (power < -1e-3).any()  # some power is negative: not regenerated
        assert np.isclose(power, 0.0, atol=1e-12).sum() >= 12  # rest at both ends: p = 0 there
    fine = layout.profile(point, 4001)
    assert fine.net_energy < fine.consumed_energy
    dense = wp.build("stewart/energy", control_points=3, samples=241, task="small", **MECHANICAL)
    assert energy_term(dense, point) == pytest.approx(fine.consumed_energy, rel=2e-5)


def test_energy_cannot_undercut_the_potential_energy_rise():
    """Whatever the grid, the dissipated form of the mechanical energy is at least the rise of
    potential energy that every rest-to-rest motion pays; integrating max(p, 0) itself is not."""
    problem = wp.build("stewart/energy", **MECHANICAL, **SMALL)
    compiled = problem.compiled()
    layout = layout_of(problem)
    model, move = layout.model, layout.move
    rise = float(model.potential_energy(move.end) - model.potential_energy(move.start))
    rng = np.random.default_rng(4)
    X = compiled.init + rng.normal(0, 0.01, (64, compiled.nx))
    X[:, compiled.variable_slices["travel_time"]] = rng.uniform(0.8, 4.0, (64, 1))
    assert compiled.evaluate(X).objective.min() >= rise - 1e-12
    fine = layout.profile(compiled.unpack(X[0]), 2001)
    assert fine.net_energy == pytest.approx(rise, rel=1e-5)


def test_swarm_searches_only_the_control_points_for_the_peak_force():
    for orientation, size in (("prescribed", 3), ("varied", 6)):
        problem = wp.build("stewart/min_force", orientation=orientation, **SMALL)
        compiled = problem.compiled()
        assert list(problem.variables) == ["control_points"]
        assert compiled.nx == 3 * size  # three free control points, no epigraph variable
        assert "peak_force" in problem.envelopes
        x = compiled.init + np.random.default_rng(1).normal(0, 0.003, compiled.nx)
        _, grid = _grid_profile(problem, compiled.unpack(x))
        peak = compiled.evaluate(x[None, :]).objective[0]
        assert peak == pytest.approx(np.abs(grid.forces).max(), rel=1e-12)


def test_ipopt_lifts_are_tight_at_its_optimum():
    """IPOPT's own (lifted) objective at its last iterate equals the swarm's exact (reduced)
    objective there: the epigraph and the positive parts sit on their maxima."""
    for name in ("stewart/min_force", "stewart/energy"):
        problem = wp.build(name, **SMALL)
        result = wp.solve(problem, "ipopt", mu_strategy="adaptive")
        assert result.success
        lifted = result.history["objective"][-1]
        assert lifted == pytest.approx(result.objective, rel=1e-6), name


@pytest.mark.parametrize("name", ["stewart/min_force", "stewart/time", "stewart/energy"])
def test_swarm_then_ipopt_solves_and_holds_limits_between_samples(name):
    problem = wp.build(name, **SMALL)
    swarm = wp.solve(problem, "pso", seed=3, max_iter=40)
    polished = wp.solve(problem, "ipopt", init=swarm)
    assert swarm.feasible and polished.success
    assert polished.objective <= swarm.objective + 1e-9
    for result in (swarm, polished):
        for site in layout_of(problem).check(result.x, count=1501).values():
            assert site.amount <= 1e-6, site


def test_mixed_cost_trades_time_for_energy():
    problem = wp.build("stewart/mixed", **SMALL)
    problem.set(mu=0.05)
    slow = wp.solve(problem, "ipopt")
    problem.set(mu=0.95)
    fast = wp.solve(problem, "ipopt", init=slow)
    assert slow.success and fast.success
    assert fast.x["travel_time"] < slow.x["travel_time"]
    layout = layout_of(problem)
    energy = [layout.profile(r.x).electrical_energy(layout.actuator) for r in (slow, fast)]
    assert energy[1] > energy[0]


def test_varied_orientation_never_needs_more_force_than_constant():
    constant = wp.build("stewart/min_force", **SMALL)
    varied = wp.build("stewart/min_force", orientation="varied", **SMALL)
    first = wp.solve(constant, "ipopt")
    second = wp.solve(varied, "ipopt")
    assert first.success and second.success
    assert second.objective <= first.objective + 1e-6


def test_swarm_is_deterministic():
    problem = wp.build("stewart/time", **SMALL)
    a = wp.solve(problem, "pso", seed=11, max_iter=8)
    b = wp.solve(problem, "pso", seed=11, max_iter=8)
    np.testing.assert_array_equal(a.x["control_points"], b.x["control_points"])
    assert a.history == b.history


def test_unreachable_end_pose_is_named():
    home = layout_of(wp.build("stewart/time", **SMALL)).platform.home_pose
    far = Move(start=home, end=home + np.array([0, 0, 0.2, 0, 0, 0]))
    with pytest.raises(DeclarationError, match=r"end pose .* unreachable: leg \d"):
        wp.build("stewart/time", move=far, **SMALL)


def test_singular_start_pose_is_named():
    model = StewartModel()
    home = model.platform.home_pose
    det0 = model.jacobian_det(home)
    yawed = lambda angle: home + np.array([0, 0, 0, 0, 0, angle])  # noqa: E731
    singular = yawed(brentq(lambda a: model.jacobian_det(yawed(a)) / det0, 1.0, 2.0))
    move = Move(start=singular, end=home)
    with pytest.raises(DeclarationError, match=r"start pose .* singular.*'singularity'"):
        wp.build("stewart/min_force", orientation="varied", move=move, **SMALL)


def test_infeasible_limits_are_named():
    with pytest.raises(DeclarationError, match=r"force limit .* start pose .* leg"):
        wp.build("stewart/time", force_limit=30.0, **SMALL)
    with pytest.raises(DeclarationError, match="constant orientation"):
        start = reference_move().start
        turned = start + np.array([0, 0, 0, 0, 0, 0.1])
        wp.build("stewart/time", move=Move(start, turned), orientation="constant", **SMALL)
    with pytest.raises(UnknownNameError, match="no option 'speed'"):
        wp.build("stewart/time", speed=1.0)
    with pytest.raises(DeclarationError, match="knot_spacing must be 'uniform' or 'cosine'"):
        wp.build("stewart/time", knot_spacing="random", **SMALL)


def test_too_slow_legs_give_an_infeasible_status_that_says_where():
    problem = wp.build("stewart/min_force", leg_speed_limit=0.02, **SMALL)
    result = wp.solve(problem, "ipopt")
    assert not result.success
    assert "leg_speed" in result.violated
    where = where_violated(problem, result.x)
    assert any(line.startswith("leg_speed: violated by") and "t = " in line for line in where)
    site = layout_of(problem).check(result.x)["leg_speed"]
    assert site.amount > 0 and 0 < site.time < layout_of(problem).travel_time


def test_mixed_problem_by_swarm_then_ipopt_in_one_call():
    problem = wp.build("stewart/mixed", mu=0.5, **SMALL)
    result = wp.solve(problem, "pso-ipopt", seed=5, pso={"max_iter": 30})
    assert result.success
    assert result.stats["chosen"] == "ipopt"
    assert result.objective <= result.stats["pso"]["objective"] + 1e-9


# ---------------------------------------------------------------------- electric actuators
def test_electrical_energy_is_mechanical_power_over_efficiency_plus_copper_losses():
    """The declared electrical energy equals numpy's recomputation from the data sheet's
    numbers on the grid, with and without regeneration."""
    rng = np.random.default_rng(5)
    for regeneration in (False, True):
        problem = wp.build("stewart/energy", regeneration=regeneration, **SMALL)
        compiled = problem.compiled()
        x = compiled.init + rng.normal(0, 0.004, compiled.nx)
        x[compiled.variable_slices["travel_time"]] = 0.9
        layout, grid = _grid_profile(problem, compiled.unpack(x))
        actuator = layout.actuator
        current = grid.forces * actuator.lead / (2 * np.pi * actuator.efficiency * 0.0302)
        power = grid.power / 0.9 + 0.299 * current**2
        expected = _trapezoid(power if regeneration else np.maximum(power, 0.0), grid.times)
        assert compiled.evaluate(x[None, :]).objective[0] == pytest.approx(expected, rel=1e-12)
        assert grid.electrical_energy(actuator, regeneration) == pytest.approx(expected, rel=1e-12)
        assert (power < 0).any() if not regeneration else True


def test_without_singularity_constraint_none_is_declared():
    constrained = wp.build("stewart/time", **SMALL)
    free = wp.build("stewart/time", singularity_ratio=None, **SMALL)
    assert "singularity" in constrained.constraints and "singularity" not in free.constraints
    assert layout_of(free).check(free.compiled().unpack(free.compiled().init))


def test_declared_leg_jerks_equal_the_model_on_both_sides_of_each_knot():
    problem = wp.build("stewart/time", jerk_limit=50.0, **SMALL)
    compiled = problem.compiled()
    x = compiled.init + np.random.default_rng(3).normal(0, 0.003, compiled.nx)
    x[compiled.variable_slices["travel_time"]] = 1.1
    values = compiled.evaluate(x[None, :]).constraints[0][compiled.constraint_slices["leg_jerk"]]
    layout = layout_of(problem)
    motion = layout.motion(compiled.unpack(x))
    right = motion.sample(times=layout.tau * motion.travel_time)
    jerks = values.reshape(layout.samples, 2, 6)  # per sample: right-hand, then left-hand
    model = layout.model
    tf3 = motion.travel_time**3
    on_right = motion.path(3)(layout.tau) / tf3  # (times / t_f can round below a knot)
    want = model.leg_jerks(right.poses, right.rates, right.accels, on_right)
    np.testing.assert_allclose(jerks[:, 0], want, rtol=1e-9, atol=1e-9)
    left = motion.path(3)(np.maximum(layout.tau - 1e-9, 0)) / tf3
    want_left = model.leg_jerks(right.poses, right.rates, right.accels, left)
    np.testing.assert_allclose(jerks[:, 1], want_left, rtol=1e-9, atol=1e-9)
    assert np.abs(jerks[1:-1, 0] - jerks[1:-1, 1]).max() > 1e-3  # the jumps are seen


def test_reference_task_needs_the_tilt_it_declares():
    """The reference task's ends hold 115-126 N at rest on a det ratio of 0.45-0.46; with the
    platform's own 80 N the task is refused with the reason."""
    problem = wp.build("stewart/time", control_points=3, samples=25, orientation="varied")
    layout = layout_of(problem)
    model = layout.model
    for pose in (layout.move.start, layout.move.end):
        ratio = model.jacobian_det(pose) / layout.home_det
        assert 0.4 < ratio < 0.47
        assert 110 < np.abs(model.forces(pose, np.zeros(6), np.zeros(6))).max() < 130
    with pytest.raises(DeclarationError, match="force limit"):
        wp.build("stewart/time", force_limit=80.0, control_points=3, samples=25)


@pytest.mark.parametrize(
    "name, options",
    [
        ("stewart/min_force", {}),
        ("stewart/min_force", {"orientation": "varied"}),
        ("stewart/time", {"jerk_limit": 50.0}),
        ("stewart/energy", {}),
        ("stewart/mixed", {"energy_form": "dissipated", "orientation": "varied"}),
    ],
)
def test_matrix_declaration_evaluates_as_the_scalar_one(name, options):
    """symbolics='mx' maps the model's one-sample Function over the samples: the swarm's
    reduced form and the lifted NLP give the scalar declaration's numbers."""
    scalar = wp.build(name, **options, **SMALL)
    matrix = wp.build(name, symbolics="mx", **options, **SMALL)
    assert matrix.symbolics == "mx" and scalar.symbolics == "sx"
    a, b = scalar.compiled(), matrix.compiled()
    assert a.constraint_slices == b.constraint_slices
    rng = np.random.default_rng(4)
    X = a.init + rng.normal(0, 0.004, (5, a.nx))
    if "travel_time" in a.variable_slices:
        X[:, a.variable_slices["travel_time"]] = 1.2
    want, got = a.evaluate(X), b.evaluate(X)
    np.testing.assert_allclose(got.objective, want.objective, rtol=1e-12)
    np.testing.assert_allclose(got.constraints, want.constraints, rtol=1e-12, atol=1e-12)
    import casadi as ca

    for compiled in (a, b):
        nlp = compiled.lifted()
        f = ca.Function("f", [nlp.x, nlp.p], [nlp.f, nlp.g])
        value, g = f(compiled.lift(X[0]), compiled.parameter_vector())
        assert float(value) == pytest.approx(float(want.objective[0]), rel=1e-10)
        np.testing.assert_allclose(np.asarray(g).ravel()[: a.ng], want.constraints[0],
                                   rtol=1e-9, atol=1e-9)  # fmt: skip


def test_matrix_declaration_reaches_the_scalar_optimum():
    scalar = wp.solve(wp.build("stewart/min_force", **SMALL), "ipopt")
    matrix = wp.solve(wp.build("stewart/min_force", symbolics="mx", **SMALL), "ipopt")
    assert scalar.success and matrix.success
    assert matrix.objective == pytest.approx(scalar.objective, rel=1e-8)
