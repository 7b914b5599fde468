"""Local Gaussian processes for a transition model ``p(x_{t+1} | x_t, a_t)``, and rollouts.

Only the neighbours of the query take part in the regression (Sintov et al., section IV-D):

* **EGP** (:class:`EuclideanLocalGP`): the K Euclidean nearest training inputs (KD-tree),
  K = 100 or 1000, then the GP;
* **MLGP** (:class:`ManifoldLocalGP`): the K1 = 1000 Euclidean nearest (the closest training
  pair ``(x_h, a_h)`` among them), a diffusion map of those K1 inputs reduced to m = 3
  coordinates (distances in the GP's metric when given one: ``metric=``, the length scales),
  the K2 = 100 nearest to ``(x_h, a_h)`` *in the embedding*, then the GP.

Spaces. Every array here lives in the model's normalised space: inputs are the state-action
vector ``z = [x, a]`` with each feature min-max scaled to [0, 1]; outputs are the state change
``dx = x_{t+1} - x_t`` in the same scaled units. The GP works on ``dx / output_scale``
(``output_scale`` the global standard deviation of each output, so one kernel fits all outputs)
with the neighbourhood's mean as its constant prior mean; predictions are mapped back.

Failure is a status, never a silent NaN: a query with NaN (``invalid_input``), a kernel matrix
that stays singular (``singular_kernel``). Rollouts stop at the first such step and say why.

Support. A query farther than ``support_radius`` from every training input lies off the data.
What happens then is the data's :class:`SupportPolicy`:

* ``"extrapolate"`` (the default): predict from the nearest neighbours anyway and flag the
  prediction (``off_support``, with the distance), so a held-out path runs to its end and the
  evaluation counts how many of its steps were off the data;
* ``"widen"``: as extrapolate, and the predictive variance is raised to at least the GP's prior
  variance (far from the data the fixed hyperparameters say nothing, so neither should the
  variance claim to);
* ``"refuse"``: the old strict check, the status ``no_neighbours`` (a rollout stops there).

The radius defaults to ``SUPPORT_FACTOR`` times the 99th percentile of nearest-neighbour spacings
and can be set (``support_radius=``). What stops a rollout on the verge of failure is the
sparsity classifier (:mod:`wellposed.models.hand.failure`), not the support check.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from wellposed.models.learning.diffusion_map import DiffusionMap
from wellposed.models.learning.gaussian_process import (
    GaussianProcess,
    GPStatus,
    SquaredExponentialKernel,
)

SUPPORT_FACTOR = 5.0  # support radius: this many times the 99th percentile nearest spacing
SUPPORT_SAMPLE = 2000  # training points used to estimate the spacing
# Transition data are chains of nearly coincident consecutive states: with the default bandwidth
# (5th-neighbour distance) the kernel links mostly a state to its own trajectory's neighbours and
# the Markov chain barely mixes (eigenvalues within 1e-4 of 1, slow Lanczos). Three times it
# links neighbouring trajectories too, which is the geometry the MLGP needs.
# (The 5th-neighbour rule is kept here, by name, so the MLGP's neighbourhoods stay what they were
# validated with; the diffusion map's own default is now the Berry-Harlim rule.)
MLGP_DIFFUSION_MAP = DiffusionMap(
    components=3, neighbours=20, bandwidth_scale=3.0, bandwidth_rule="neighbour"
)


class SupportPolicy(StrEnum):
    """What a local model does with a query off the data (see the module docstring)."""

    EXTRAPOLATE = "extrapolate"  # predict, flag
    WIDEN = "widen"  # predict, flag, variance at least the prior's
    REFUSE = "refuse"  # status no_neighbours

    @classmethod
    def of(cls, value: str | SupportPolicy) -> SupportPolicy:
        try:
            return cls(value)
        except ValueError:
            raise ValueError(
                f"unknown support policy {value!r}: use one of {[p.value for p in cls]}"
            ) from None


@dataclass
class StepPrediction:
    """The predicted state change for one state-action query (normalised units).

    Attributes:
        mean: (d,) mean state change.
        variance: (d,) predictive variance of the latent change (zero for deterministic models).
        status: :class:`GPStatus`; anything but ok comes with a ``reason``.
        reason: why the prediction failed.
        neighbours: indices of the training points the GP used.
        off_support: the query lies farther than the support radius from every training input
            (predicted anyway under the extrapolate or widen policy).
        support_distance: the distance to the nearest training input (NaN when not checked).
    """

    mean: np.ndarray
    variance: np.ndarray
    status: GPStatus = GPStatus.OK
    reason: str = ""
    neighbours: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    off_support: bool = False
    support_distance: float = float("nan")

    @property
    def ok(self) -> bool:
        return self.status is GPStatus.OK

    @classmethod
    def failed(cls, outputs: int, status: GPStatus, reason: str) -> StepPrediction:
        return cls(np.full(outputs, np.nan), np.full(outputs, np.nan), status, reason)


def state_action_query(
    state: np.ndarray, action: np.ndarray, features: int, outputs: int
) -> tuple[np.ndarray, StepPrediction | None]:
    """The query ``[state, action]`` of a transition model, and its failed prediction if any.

    Returns:
        ``(query, None)``; when some feature is not finite, the query and an
        'invalid_input' prediction of ``outputs`` NaNs saying which.

    Raises:
        ValueError: when the query has not ``features`` entries.
    """
    query = np.concatenate([np.ravel(state), np.ravel(action)]).astype(float)
    if query.size != features:
        raise ValueError(f"query has {query.size} features, expected {features}")
    if not np.isfinite(query).all():
        bad = np.flatnonzero(~np.isfinite(query)).tolist()
        return query, StepPrediction.failed(
            outputs, GPStatus.INVALID_INPUT, f"query features {bad} are not finite"
        )
    return query, None


class TransitionModel(Protocol):
    """Anything that predicts a state change from a normalised state and action."""

    outputs: int

    def predict(self, state: np.ndarray, action: np.ndarray) -> StepPrediction: ...


@dataclass
class TransitionData:
    """Training transitions in normalised units, with the KD-tree over their inputs.

    Attributes:
        inputs: (N, n + a) state-action vectors ``[x, a]``.
        outputs: (N, n) state changes ``x_{t+1} - x_t``.
        output_scale: (n,) standard deviation of each output (the GP's unit).
        support_radius: a query farther than this from every input is off the data.
        support_policy: what the models do with such a query (:class:`SupportPolicy`).
    """

    inputs: np.ndarray
    outputs: np.ndarray
    output_scale: np.ndarray
    support_radius: float
    tree: cKDTree
    support_policy: SupportPolicy = SupportPolicy.EXTRAPOLATE

    def __post_init__(self) -> None:
        self.support_policy = SupportPolicy.of(self.support_policy)

    @classmethod
    def build(
        cls,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        support_radius: float | None = None,
        support_policy: str | SupportPolicy = SupportPolicy.EXTRAPOLATE,
    ) -> TransitionData:
        """From normalised states (N, n), actions (N, a) and next states (N, n).

        Rows with NaN are dropped (a real log may have them); ``support_radius`` defaults to
        ``SUPPORT_FACTOR`` times the 99th percentile of nearest-neighbour spacings;
        ``support_policy`` is 'extrapolate' (flag, default), 'widen' or 'refuse'.

        Raises:
            ValueError: when no finite row is left, the shapes disagree, the radius is not
                positive or the policy is unknown.
        """
        policy = SupportPolicy.of(support_policy)
        if support_radius is not None and not support_radius > 0:
            raise ValueError(f"support_radius must be positive, got {support_radius}")
        states, actions, next_states = (
            np.atleast_2d(np.asarray(a, dtype=float)) for a in (states, actions, next_states)
        )
        if not (len(states) == len(actions) == len(next_states)) or (
            states.shape != next_states.shape
        ):
            raise ValueError(
                f"shapes disagree: states {states.shape}, actions {actions.shape}, "
                f"next states {next_states.shape}"
            )
        inputs = np.hstack([states, actions])
        outputs = next_states - states
        keep = np.isfinite(inputs).all(1) & np.isfinite(outputs).all(1)
        if keep.sum() < 2:
            raise ValueError(f"only {int(keep.sum())} finite transitions; need at least 2")
        inputs, outputs = inputs[keep], outputs[keep]
        scale = outputs.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        tree = cKDTree(inputs)
        if support_radius is None:
            sample = inputs[:: max(1, len(inputs) // SUPPORT_SAMPLE)]
            spacing, _ = tree.query(sample, k=2)
            support_radius = SUPPORT_FACTOR * max(float(np.percentile(spacing[:, 1], 99)), 1e-6)
        return cls(inputs, outputs, scale, float(support_radius), tree, policy)

    @property
    def state_dimension(self) -> int:
        return self.outputs.shape[1]

    def support(self, query: np.ndarray) -> tuple[float, bool]:
        """Distance from ``query`` to the nearest training input, and whether it is off the data."""
        distance = float(self.nearest(query, 1)[0][0])
        return distance, distance > self.support_radius

    def off_support_prediction(self, outputs: int, distance: float) -> StepPrediction:
        """The refuse policy's answer to a query off the data."""
        return StepPrediction.failed(
            outputs,
            GPStatus.NO_NEIGHBOURS,
            f"nearest training input is {distance:.3g} away, beyond the support radius "
            f"{self.support_radius:.3g} (query outside the data; policy 'refuse')",
        )

    def standardised(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inputs, centred standardised outputs and their mean for a neighbourhood."""
        scaled = self.outputs[indices] / self.output_scale
        mean = scaled.mean(axis=0)
        return self.inputs[indices], scaled - mean, mean

    def nearest(self, query: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``count`` nearest training inputs: (distances, indices), nearest first."""
        count = min(count, len(self.inputs))
        distances, indices = self.tree.query(query, k=count)
        return np.atleast_1d(distances), np.atleast_1d(indices)


class LocalGP:
    """Shared machinery of the local GPs: query checks, the GP on a neighbourhood.

    Args:
        data: the training transitions.
        kernel: fixed hyperparameters for the standardised outputs (fit them with
            ``hand/gp_hyperparameters``).
    """

    name = "local GP"

    def __init__(self, data: TransitionData, kernel: SquaredExponentialKernel):
        if kernel.dimension != data.inputs.shape[1]:
            raise ValueError(
                f"kernel has {kernel.dimension} length scales, inputs have "
                f"{data.inputs.shape[1]} features"
            )
        self.data = data
        self.kernel = kernel
        self.outputs = data.state_dimension

    def neighbourhood(self, query: np.ndarray) -> np.ndarray:
        """Indices of the training points the GP regresses on (subclasses)."""
        raise NotImplementedError

    def predict(self, state: np.ndarray, action: np.ndarray) -> StepPrediction:
        """Predicted state change at normalised ``state`` (n,) and ``action`` (a,)."""
        query, invalid = state_action_query(state, action, self.data.inputs.shape[1], self.outputs)
        if invalid is not None:
            return invalid
        distance, off = self.data.support(query)
        policy = self.data.support_policy
        if off and policy is SupportPolicy.REFUSE:
            return self.data.off_support_prediction(self.outputs, distance)
        prediction = self.regress(query, self.neighbourhood(query))
        prediction.support_distance, prediction.off_support = distance, off
        if off and policy is SupportPolicy.WIDEN and prediction.ok:
            prior = self.kernel.signal_variance * self.data.output_scale**2
            prediction.variance = np.maximum(prediction.variance, prior)
        return prediction

    def regress(
        self, query: np.ndarray, indices: np.ndarray, kernel: SquaredExponentialKernel | None = None
    ) -> StepPrediction:
        """GP regression on the neighbourhood ``indices``, mapped back to state-change units.

        ``kernel`` replaces the model's fixed hyperparameters for this query (a per-query refit).
        """
        inputs, targets, mean = self.data.standardised(indices)
        process = GaussianProcess(kernel or self.kernel).fit(inputs, targets, prior_mean=None)
        if not process.ok:
            return StepPrediction.failed(self.outputs, process.status, process.reason)
        prediction = process.predict(query[None, :])
        scale = self.data.output_scale
        return StepPrediction(
            (prediction.mean[0] + mean) * scale,
            prediction.variance[0] * scale**2,
            neighbours=indices,
        )


class EuclideanLocalGP(LocalGP):
    """EGP: the GP on the ``neighbours`` Euclidean nearest training inputs."""

    def __init__(
        self, data: TransitionData, kernel: SquaredExponentialKernel, neighbours: int = 100
    ):
        super().__init__(data, kernel)
        self.count = neighbours
        self.name = f"EGP{neighbours}"

    def neighbourhood(self, query: np.ndarray) -> np.ndarray:
        return self.data.nearest(query, self.count)[1]


class ManifoldLocalGP(LocalGP):
    """MLGP: K1 Euclidean neighbours, a diffusion map of them, K2 nearest in the embedding.

    Args:
        data: the training transitions.
        kernel: the GP's hyperparameters.
        first_neighbours: K1 (the paper: 1000).
        second_neighbours: K2 (the paper: 100).
        diffusion_map: the embedding settings; by default m = 3 components, a 20-neighbour
            sparse kernel and three times the default bandwidth (see
            :data:`MLGP_DIFFUSION_MAP`).
        metric: per-feature length scales the diffusion map measures distances in (each
            feature divided by its scale, capped at the feature's unit range); None: the plain
            Euclidean distance of the normalised inputs.

    When the K1 points' kernel graph splits, only the component of ``(x_h, a_h)`` is embedded:
    points of other components are unreachable along the manifold.

    Metric. The paper's GP kernel (eq. 3) weighs the features (``||.||_w``); so did the
    authors' neighbour search. With the plain distance, a diffusion map of 1000 points in
    eight features resolves only the three slowest directions, and its 100 nearest spread
    along features the GP is most sensitive to (on the simulator's set, conf 6: their median
    distance often beyond the 100th Euclidean neighbour's). Measured in the GP's own metric
    (length scales fitted on Euclidean neighbourhoods: ``build_models(mlgp_metric="kernel")``
    passes the EGP100's), the map
    resolves what the regression needs; a scale beyond a feature's range is capped at the
    range (the output hardly varies along it, but the points still lie apart there). Chosen
    by validation inside the training set (see ``benchmarks/hand.py``), not by the test paths.
    """

    def __init__(
        self,
        data: TransitionData,
        kernel: SquaredExponentialKernel,
        first_neighbours: int = 1000,
        second_neighbours: int = 100,
        diffusion_map: DiffusionMap | None = None,
        metric: np.ndarray | None = None,
    ):
        super().__init__(data, kernel)
        self.first = first_neighbours
        self.second = second_neighbours
        self.diffusion_map = diffusion_map or MLGP_DIFFUSION_MAP
        self.name = "MLGP"
        self.split_maps = 0  # how often the K1 points' kernel graph split into components
        self.metric = None
        if metric is not None:
            metric = np.asarray(metric, dtype=float)
            if metric.shape != (data.inputs.shape[1],) or not np.all(metric > 0):
                raise ValueError(
                    f"metric must be {data.inputs.shape[1]} positive length scales, "
                    f"got {metric.tolist()}"
                )
            self.metric = np.minimum(metric, 1.0)  # normalised features span [0, 1]

    def neighbourhood(self, query: np.ndarray) -> np.ndarray:
        _, indices = self.data.nearest(query, self.first)
        if len(indices) <= self.second:
            return indices
        points = self.data.inputs[indices]
        if self.metric is not None:
            points = points / self.metric
        embedding = self.diffusion_map.fit(points, anchor=0)
        members = indices[embedding.members]  # sorted positions: (x_h, a_h) stays first
        if not embedding.connected:
            self.split_maps += 1
        if len(members) < self.second:
            # the anchor's component is smaller than K2: all of it, then the Euclidean nearest
            others = indices[~np.isin(indices, members)]
            return np.concatenate([members, others[: self.second - len(members)]])
        coordinates = embedding.coordinates
        gaps = np.sum((coordinates - coordinates[0]) ** 2, axis=1)  # from (x_h, a_h)
        chosen = np.argpartition(gaps, self.second - 1)[: self.second]
        return members[np.sort(chosen)]


@dataclass
class Rollout:
    """A multi-step open-loop prediction in normalised state units.

    Attributes:
        states: (T + 1, n) mean path, or (S, T + 1, n) sampled paths; rows past a failure are NaN
            only after ``steps`` (the ``status`` says so).
        steps: how many steps were predicted (T when completed).
        status: 'completed', or the failed step's status ('no_neighbours', 'invalid_input',
            'singular_kernel', 'predicted_failure').
        reason: what stopped the rollout, with the step index.
        variances: (T, n) predictive variances along the mean path.
        off_support: (T,) True where a step's query was off the training data (predicted and
            flagged under the extrapolate / widen policies); False past ``steps``.
    """

    states: np.ndarray
    steps: int
    status: str = "completed"
    reason: str = ""
    variances: np.ndarray | None = None
    off_support: np.ndarray | None = None

    @property
    def off_support_steps(self) -> int:
        """How many of the predicted steps were off the data."""
        return 0 if self.off_support is None else int(np.sum(self.off_support[: self.steps]))

    @property
    def completed(self) -> bool:
        return self.status == "completed"


def rollout_mean(
    model: TransitionModel,
    start: np.ndarray,
    actions: np.ndarray,
    failure_check: Callable[[np.ndarray, np.ndarray], bool] | None = None,
) -> Rollout:
    """Open-loop rollout of the mean prediction: ``x_{t+1} = x_t + E[dx | x_t, a_t]``.

    Args:
        model: the transition model.
        start: (n,) normalised start state.
        actions: (T, a) normalised actions.
        failure_check: optional ``(state, action) -> True`` if the pair is on the verge of
            failure (the sparsity classifier); the rollout then stops with 'predicted_failure'.
    """
    actions = np.atleast_2d(actions)
    states = np.full((len(actions) + 1, len(start)), np.nan)
    variances = np.full((len(actions), len(start)), np.nan)
    off = np.zeros(len(actions), dtype=bool)
    states[0] = start
    for t, action in enumerate(actions):
        if failure_check is not None and failure_check(states[t], action):
            return Rollout(
                states,
                t,
                "predicted_failure",
                f"step {t}: state-action flagged on the verge of failure",
                variances,
                off,
            )
        step = model.predict(states[t], action)
        if not step.ok:
            return Rollout(states, t, str(step.status), f"step {t}: {step.reason}", variances, off)
        states[t + 1] = states[t] + step.mean
        variances[t] = step.variance
        off[t] = step.off_support
    return Rollout(states, len(actions), variances=variances, off_support=off)


def rollout_sampled(
    model: TransitionModel,
    starts: np.ndarray,
    actions: np.ndarray,
    rng: np.random.Generator,
    noise_variance: Sequence[float] | float = 0.0,
) -> Rollout:
    """Propagate the predicted distribution: each path draws its next state from the GP.

    Each of the S paths samples ``x_{t+1} ~ N(x_t + mu, diag(var))`` at every step (eq. 2 for a
    single query point). Paths that reach a failed prediction stop; the rollout's status is the
    first such failure, and ``steps`` the number of steps every path completed.

    Args:
        model: the transition model (a deterministic one gives zero variance).
        starts: (S, n) start states (sampled from the start distribution by the caller).
        actions: (T, a) the action sequence.
        rng: the random generator (same state, same paths).
        noise_variance: observation noise added to each draw (normalised units squared).
    """
    starts = np.atleast_2d(starts)
    actions = np.atleast_2d(actions)
    paths = np.full((len(starts), len(actions) + 1, starts.shape[1]), np.nan)
    paths[:, 0] = starts
    alive = np.ones(len(starts), dtype=bool)
    status, reason, completed = "completed", "", len(actions)
    extra = np.asarray(noise_variance, dtype=float)
    for t, action in enumerate(actions):
        draws = rng.standard_normal(paths[:, 0].shape)
        for s in np.flatnonzero(alive):
            step = model.predict(paths[s, t], action)
            if not step.ok:
                alive[s] = False
                if status == "completed":
                    status, reason = str(step.status), f"path {s}, step {t}: {step.reason}"
                completed = min(completed, t)
                continue
            spread = np.sqrt(np.maximum(step.variance + extra, 0.0))
            paths[s, t + 1] = paths[s, t] + step.mean + spread * draws[s]
    return Rollout(paths, completed, status, reason)
