"""Local GPs (EGP, MLGP) against a global GP on small data; statuses; rollouts."""

from dataclasses import replace

import numpy as np
import pytest

from wellposed.models.learning.gaussian_process import (
    GaussianProcess,
    GPStatus,
    SquaredExponentialKernel,
)
from wellposed.models.learning.local_gp import (
    EuclideanLocalGP,
    ManifoldLocalGP,
    SupportPolicy,
    TransitionData,
    rollout_mean,
    rollout_sampled,
)

KERNEL = SquaredExponentialKernel(np.array([0.25, 0.25, 0.5]), 1.0, 1e-4)


def drift(states, actions):
    """A smooth state change depending on the state and the action."""
    return 0.02 * np.column_stack(
        [np.sin(3 * states[:, 0]) + actions[:, 0], np.cos(2 * states[:, 1]) - actions[:, 0]]
    )


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    states = rng.random((400, 2))
    actions = rng.integers(0, 2, (400, 1)).astype(float)
    return TransitionData.build(states, actions, states + drift(states, actions))


def global_prediction(data, query):
    inputs, targets, mean = data.standardised(np.arange(len(data.inputs)))
    process = GaussianProcess(KERNEL).fit(inputs, targets)
    return (process.predict(query[None]).mean[0] + mean) * data.output_scale


def test_egp_with_every_point_is_the_global_gp(data):
    query = np.array([0.4, 0.6, 1.0])
    local = EuclideanLocalGP(data, KERNEL, neighbours=len(data.inputs)).predict(
        query[:2], query[2:]
    )
    assert local.ok
    np.testing.assert_allclose(local.mean, global_prediction(data, query), rtol=1e-10)


def test_mlgp_with_k1_equal_k2_is_the_global_gp(data):
    query = np.array([0.3, 0.2, 0.0])
    n = len(data.inputs)
    local = ManifoldLocalGP(data, KERNEL, first_neighbours=n, second_neighbours=n).predict(
        query[:2], query[2:]
    )
    np.testing.assert_allclose(local.mean, global_prediction(data, query), rtol=1e-10)


@pytest.mark.parametrize("kind", ["egp", "mlgp"])
def test_local_predictions_are_close_to_the_global_gp_and_the_truth(data, kind):
    model = (
        EuclideanLocalGP(data, KERNEL, neighbours=60)
        if kind == "egp"
        else ManifoldLocalGP(data, KERNEL, first_neighbours=200, second_neighbours=60)
    )
    rng = np.random.default_rng(1)
    errors, truth_errors = [], []
    for _ in range(15):
        state, action = 0.1 + 0.8 * rng.random(2), rng.integers(0, 2, 1).astype(float)
        prediction = model.predict(state, action)
        assert prediction.ok and len(prediction.neighbours) == 60
        query = np.concatenate([state, action])
        errors.append(np.abs(prediction.mean - global_prediction(data, query)))
        truth_errors.append(np.abs(prediction.mean - drift(state[None], action[None])[0]))
    assert np.max(errors) < 0.05 * data.output_scale.max()
    assert np.max(truth_errors) < 0.05 * data.output_scale.max()


def test_mlgp_picks_neighbours_along_the_manifold():
    # two parallel strands 0.05 apart; along-strand distance matters, the other strand is near
    # in Euclidean terms but far along the data's manifold (no points in between)
    t = np.linspace(0, 1, 300)
    strand_a = np.column_stack([t, np.zeros_like(t)])
    strand_b = np.column_stack([t, np.full_like(t, 0.05)])
    states = np.vstack([strand_a, strand_b])
    actions = np.zeros((600, 1))
    next_states = states + np.column_stack([np.zeros(600), np.r_[np.zeros(300), np.ones(300)]])
    data = TransitionData.build(states, actions, 0.01 * next_states + 0.99 * states)
    kernel = SquaredExponentialKernel(np.array([0.2, 0.2, 1.0]), 1.0, 1e-4)
    egp = EuclideanLocalGP(data, kernel, neighbours=40).predict([0.5, 0.0], [0.0])
    mlgp = ManifoldLocalGP(data, kernel, first_neighbours=120, second_neighbours=40).predict(
        [0.5, 0.0], [0.0]
    )
    assert np.mean(egp.neighbours >= 300) > 0.1  # Euclidean: both strands
    assert np.all(mlgp.neighbours < 300)  # diffusion map: the query's strand only


def test_mlgp_metric_measures_the_diffusion_map_in_the_kernels_length_scales():
    # a 2-D sheet: the output varies fast along x and hardly along y; in the kernel's metric
    # (x scale 0.05, y scale 1) the embedding's neighbours keep close in x
    rng = np.random.default_rng(3)
    states = rng.random((1500, 2))
    actions = np.zeros((1500, 1))
    data = TransitionData.build(states, actions, states + 0.01 * np.sin(20 * states[:, :1]))
    kernel = SquaredExponentialKernel(np.array([0.05, 1.0, 1.0]), 1.0, 1e-4)
    query = np.array([0.5, 0.5, 0.0])

    def spread_in_x(metric):
        model = ManifoldLocalGP(data, kernel, 600, 60, metric=metric)
        return np.median(np.abs(data.inputs[model.neighbourhood(query), 0] - 0.5))

    plain, weighted = spread_in_x(None), spread_in_x(kernel.lengthscales)
    assert weighted < 0.5 * plain
    # scales at or beyond the unit range of every feature measure what the plain map does
    same = ManifoldLocalGP(data, kernel, 600, 60, metric=np.array([1.0, 3.0, 9.0]))
    plain_model = ManifoldLocalGP(data, kernel, 600, 60)
    np.testing.assert_array_equal(same.neighbourhood(query), plain_model.neighbourhood(query))
    with pytest.raises(ValueError, match="metric must be 3 positive length scales"):
        ManifoldLocalGP(data, kernel, metric=np.array([1.0, 0.0, 1.0]))


def refusing(data):
    return replace(data, support_policy="refuse")


def test_query_outside_the_data_and_nan_query_give_statuses(data):
    model = EuclideanLocalGP(refusing(data), KERNEL, neighbours=30)
    far = model.predict(np.array([5.0, 5.0]), np.array([0.0]))
    assert far.status is GPStatus.NO_NEIGHBOURS and "outside the data" in far.reason
    assert np.isnan(far.mean).all()
    nan = model.predict(np.array([np.nan, 0.5]), np.array([0.0]))
    assert nan.status is GPStatus.INVALID_INPUT and "[0]" in nan.reason
    with pytest.raises(ValueError, match="query has 2 features, expected 3"):
        model.predict(np.array([0.5]), np.array([0.0]))


def test_nan_rows_of_a_real_log_are_dropped():
    states = np.random.default_rng(2).random((50, 2))
    next_states = states + 0.01
    next_states[7] = np.nan
    data = TransitionData.build(states, np.zeros((50, 1)), next_states)
    assert len(data.inputs) == 49 and np.isfinite(data.outputs).all()


def test_mean_rollout_iterates_predictions_and_stops_outside_the_data(data):
    model = EuclideanLocalGP(data, KERNEL, neighbours=40)
    actions = np.ones((30, 1))
    rollout = rollout_mean(model, np.array([0.5, 0.5]), actions)
    state = np.array([0.5, 0.5])
    for t in range(3):
        state = state + model.predict(state, actions[t]).mean
    np.testing.assert_allclose(rollout.states[3], state)
    # a large constant push leaves the unit square: refused, the rollout stops and says where
    pushed = EuclideanLocalGP(refusing(data), KERNEL, neighbours=40)
    escaping = rollout_mean(_Scaled(pushed, 20.0), np.array([0.5, 0.5]), actions)
    assert escaping.status == "no_neighbours" and escaping.steps < 30
    assert f"step {escaping.steps}" in escaping.reason
    # the default policy flags the same steps and goes on to the end
    flagged = rollout_mean(
        _Scaled(EuclideanLocalGP(data, KERNEL, neighbours=40), 20.0), np.array([0.5, 0.5]), actions
    )
    assert flagged.completed and flagged.steps == 30
    assert not flagged.off_support[: escaping.steps].any()
    assert flagged.off_support[escaping.steps :].all()
    assert flagged.off_support_steps == 30 - escaping.steps
    np.testing.assert_array_equal(
        flagged.states[: escaping.steps + 1], escaping.states[: escaping.steps + 1]
    )


def test_support_policies_flag_widen_or_refuse_a_query_off_the_data():
    rng = np.random.default_rng(4)
    states = rng.random((300, 2))
    actions = np.zeros((300, 1))
    nexts = states + drift(states, actions)
    far_state, action = np.array([1.6, 0.5]), np.array([0.0])
    answers = {}
    for policy in SupportPolicy:
        data = TransitionData.build(states, actions, nexts, support_policy=policy)
        answers[policy.value] = (
            EuclideanLocalGP(data, KERNEL, neighbours=30).predict(far_state, action),
            EuclideanLocalGP(data, KERNEL, neighbours=30).predict(np.array([0.5, 0.5]), action),
        )
    extrapolated, inside = answers["extrapolate"]
    assert extrapolated.ok and extrapolated.off_support and not inside.off_support
    assert extrapolated.support_distance == pytest.approx(
        np.min(np.linalg.norm(states - far_state, axis=1)), rel=1e-12
    )
    widened, widened_inside = answers["widen"]
    np.testing.assert_array_equal(widened.mean, extrapolated.mean)
    prior = KERNEL.signal_variance * TransitionData.build(states, actions, nexts).output_scale ** 2
    assert np.all(widened.variance >= prior) and np.all(extrapolated.variance < prior)
    np.testing.assert_array_equal(widened_inside.variance, inside.variance)  # only off the data
    refused, _ = answers["refuse"]
    assert refused.status is GPStatus.NO_NEIGHBOURS and "'refuse'" in refused.reason
    # a settable radius: wide enough, the same query is inside
    wide = TransitionData.build(states, actions, nexts, support_radius=1.0, support_policy="refuse")
    assert EuclideanLocalGP(wide, KERNEL, neighbours=30).predict(far_state, action).ok
    with pytest.raises(ValueError, match="unknown support policy 'stop'"):
        TransitionData.build(states, actions, nexts, support_policy="stop")
    with pytest.raises(ValueError, match="support_radius must be positive"):
        TransitionData.build(states, actions, nexts, support_radius=0.0)


class _Scaled:
    """A model whose steps are a multiple of another's (drives a rollout out of the data)."""

    def __init__(self, model, factor):
        self.model, self.factor, self.outputs = model, factor, model.outputs

    def predict(self, state, action):
        step = self.model.predict(state, action)
        step.mean = step.mean * self.factor
        return step


def test_sampled_rollouts_repeat_with_the_seed_and_spread(data):
    model = EuclideanLocalGP(data, KERNEL, neighbours=40)
    starts = np.tile([0.5, 0.5], (6, 1))
    actions = np.zeros((8, 1))
    first = rollout_sampled(model, starts, actions, np.random.default_rng(3))
    second = rollout_sampled(model, starts, actions, np.random.default_rng(3))
    assert first.completed and np.array_equal(first.states, second.states)
    assert first.states.shape == (6, 9, 2)
    assert np.all(first.states[:, -1].std(axis=0) > 0)
    mean_path = rollout_mean(model, starts[0], actions).states
    assert np.abs(first.states.mean(axis=0) - mean_path).max() < 0.1


def test_a_rollout_into_a_predicted_failure_stops_with_that_status(data):
    model = EuclideanLocalGP(data, KERNEL, neighbours=30)
    steps = {"n": 0}

    def verge_after_three(state, action):
        steps["n"] += 1
        return steps["n"] > 3

    rollout = rollout_mean(model, np.array([0.5, 0.5]), np.ones((10, 1)), verge_after_three)
    assert rollout.status == "predicted_failure" and rollout.steps == 3
    assert "step 3" in rollout.reason and np.isfinite(rollout.states[:4]).all()
