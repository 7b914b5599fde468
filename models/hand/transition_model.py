"""Transition models of the hand in physical units: a feature configuration, the min-max
normaliser and a model in normalised units (EGP, MLGP or the NN baseline), behind one interface.

``predict(state, action)`` takes a state (the configuration's features, SI units) and an action
``delta * gamma`` (rad) and returns the predicted next state with its standard deviation; the
rollouts propagate the mean or sampled paths. Statuses come through unchanged (a NaN
observation stays ``invalid_input``); a query off the training data is predicted and flagged
(``off_support``) or refused (``no_neighbours``), as the prepared data's support policy says
(:func:`prepare`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from wellposed.models.hand.data import MinMaxNormaliser, TransitionDataset
from wellposed.models.hand.nn_baseline import NeuralTransitionModel
from wellposed.models.learning.diffusion_map import DiffusionMap
from wellposed.models.learning.gaussian_process import GPStatus, SquaredExponentialKernel
from wellposed.models.learning.local_gp import (
    EuclideanLocalGP,
    ManifoldLocalGP,
    Rollout,
    SupportPolicy,
    TransitionData,
    TransitionModel,
    rollout_mean,
    rollout_sampled,
)


@dataclass
class PhysicalPrediction:
    """A next-state prediction in the state's own units.

    Attributes:
        next_state: (n,) predicted mean next state (NaN unless ok).
        std: (n,) predictive standard deviation of the change (zero for the NN).
        status: the model's status; ``reason`` says why when not ok.
        off_support: the query was off the training data (predicted anyway, flagged).
    """

    next_state: np.ndarray
    std: np.ndarray
    status: GPStatus = GPStatus.OK
    reason: str = ""
    off_support: bool = False

    @property
    def ok(self) -> bool:
        return self.status is GPStatus.OK


@dataclass
class PreparedData:
    """A dataset restricted to a feature configuration and normalised.

    Attributes:
        columns: the state features used.
        normaliser: fitted on this (training) data.
        data: normalised transitions with their KD-tree.
    """

    columns: list[str]
    normaliser: MinMaxNormaliser
    data: TransitionData


def prepare(
    dataset: TransitionDataset,
    columns: Sequence[str],
    support_radius: float | None = None,
    support_policy: str | SupportPolicy = SupportPolicy.EXTRAPOLATE,
) -> PreparedData:
    """Normalise the trainable rows of ``dataset`` for the state features ``columns``.

    Args:
        dataset: the training transitions.
        columns: the state features (names of ``dataset.state_columns``).
        support_radius: off-data distance in normalised units; None: ``SUPPORT_FACTOR`` times
            the 99th percentile nearest-neighbour spacing.
        support_policy: 'extrapolate' (default: predict and flag, so a real held-out path runs
            to its end), 'widen' (also raise the variance to the prior's) or 'refuse'.
    """
    states, actions, nexts = dataset.trainable().arrays(columns)
    normaliser = MinMaxNormaliser.fit(states, actions, nexts)
    data = TransitionData.build(
        normaliser.state(states),
        normaliser.action(actions),
        normaliser.state(nexts),
        support_radius=support_radius,
        support_policy=support_policy,
    )
    return PreparedData(list(columns), normaliser, data)


class HandTransitionModel:
    """A normalised-space transition model wrapped for physical states and actions.

    Args:
        prepared: the normalised training data and its normaliser.
        model: the model in normalised units (EGP, MLGP or NN).
        name: label for tables ('EGP100', 'MLGP', 'NN', ...).
    """

    def __init__(self, prepared: PreparedData, model: TransitionModel, name: str):
        self.prepared = prepared
        self.columns = prepared.columns
        self.normaliser = prepared.normaliser
        self.model = model
        self.name = name

    def normalised(self, state: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.normaliser.state(state), self.normaliser.action(action)

    def predict(self, state: np.ndarray, action: np.ndarray) -> PhysicalPrediction:
        """Next state for a physical ``state`` (n,) and action (2,) in rad."""
        z_state, z_action = self.normalised(state, action)
        step = self.model.predict(z_state, z_action)
        if not step.ok:
            nan = np.full(len(self.columns), np.nan)
            return PhysicalPrediction(nan, nan.copy(), step.status, step.reason)
        change = self.normaliser.change_back(step.mean)
        std = self.normaliser.change_back(np.sqrt(np.maximum(step.variance, 0.0)))
        return PhysicalPrediction(
            np.asarray(state, dtype=float) + change, std, off_support=step.off_support
        )

    def rollout(
        self,
        start: np.ndarray,
        actions: np.ndarray,
        failure_check: Callable[[np.ndarray, np.ndarray], bool] | None = None,
    ) -> Rollout:
        """Open-loop mean rollout; states come back in physical units.

        Args:
            start: (n,) physical start state.
            actions: (T, 2) actions (rad).
            failure_check: ``(normalised state, normalised action) -> True`` on the verge of
                failure (a :class:`~wellposed.models.hand.failure.SparsityClassifier` built on
                the same prepared data); the rollout then stops with 'predicted_failure'.
        """
        normalised = rollout_mean(
            self.model,
            self.normaliser.state(start),
            self.normaliser.action(actions),
            failure_check,
        )
        return _to_physical(normalised, self.normaliser)

    def rollout_sampled(
        self, starts: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> Rollout:
        """Propagated distribution: one sampled path per start (physical units)."""
        normalised = rollout_sampled(
            self.model, self.normaliser.state(starts), self.normaliser.action(actions), rng
        )
        return _to_physical(normalised, self.normaliser)


def _to_physical(rollout: Rollout, normaliser: MinMaxNormaliser) -> Rollout:
    variances = None
    if rollout.variances is not None:
        variances = rollout.variances * normaliser.state_span**2
    return Rollout(
        normaliser.state_back(rollout.states),
        rollout.steps,
        rollout.status,
        rollout.reason,
        variances,
        rollout.off_support,
    )


def euclidean_gp(
    prepared: PreparedData, kernel: SquaredExponentialKernel, neighbours: int = 100
) -> HandTransitionModel:
    """EGP with ``neighbours`` Euclidean nearest neighbours (EGP100, EGP1000)."""
    model = EuclideanLocalGP(prepared.data, kernel, neighbours)
    return HandTransitionModel(prepared, model, f"EGP{neighbours}")


def manifold_gp(
    prepared: PreparedData,
    kernel: SquaredExponentialKernel,
    first_neighbours: int = 1000,
    second_neighbours: int = 100,
    diffusion_map: DiffusionMap | None = None,
    metric: np.ndarray | None = None,
) -> HandTransitionModel:
    """MLGP: K1 Euclidean neighbours, a diffusion map (m = 3) in ``metric`` (length scales;
    None: plain Euclidean), K2 in the embedding."""
    model = ManifoldLocalGP(
        prepared.data, kernel, first_neighbours, second_neighbours, diffusion_map, metric
    )
    return HandTransitionModel(prepared, model, "MLGP")


def neural_network(
    prepared: PreparedData, seed: int = 0, max_iter: int = 200, hidden: tuple[int, ...] = (72, 72)
) -> HandTransitionModel:
    """The paper's NN baseline (two hidden ReLU layers of 72 units), trained on the data."""
    model = NeuralTransitionModel(hidden=hidden, seed=seed, max_iter=max_iter).fit(prepared.data)
    return HandTransitionModel(prepared, model, "NN")
