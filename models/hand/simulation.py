"""Quasi-static stepping of the simulated adaptive hand, with drop and overload detection.

One *transition* applies an action ``a = delta * (gamma_1, gamma_2)``, ``gamma_i in {-1, 0, 1}``,
to the servos' commanded angles, ramps the command in over ``ramp_steps`` MuJoCo steps and then
steps until the system has settled (every joint speed below ``settle_speed`` for
``settle_window`` steps), so each observation is an equilibrium: the quasi-static assumption of
the paper. The observation is then checked for failure:

* **drop**: a finger has lost contact with the object, or the pads' friction can no longer
  hold the object's weight along its axis (``mu (N_1 + N_2) < m g``);
* **overload**: a servo's load exceeds ``overload_torque``.

Observations (hand frame, SI units; see :mod:`wellposed.models.hand.mjcf`) are the 14 measured
features of the paper, in :data:`FEATURE_NAMES` order: the object position, the mid-length
marker of each of the four links, the two servo angles and the two servo loads. Optional
Gaussian measurement noise (camera and servo readings) comes from the simulation's seeded
generator; the physics itself is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import mujoco
import numpy as np

from wellposed.models.hand.mjcf import FINGERS, LINKS, HandParameters, hand_xml

LINK_FEATURES = tuple(
    f"{finger}_{link}_{axis}" for finger in FINGERS for link in LINKS for axis in ("x", "y")
)
FEATURE_NAMES = (
    "object_x",
    "object_y",
    *LINK_FEATURES,
    "actuator1_angle",
    "actuator2_angle",
    "actuator1_load",
    "actuator2_load",
)
FEATURE_UNITS = {name: "m" for name in FEATURE_NAMES[:10]} | {
    "actuator1_angle": "rad",
    "actuator2_angle": "rad",
    "actuator1_load": "N m",
    "actuator2_load": "N m",
}
FOUR_ACTIONS = np.array([[-1, -1], [1, 1], [-1, 1], [1, -1]])  # the paper's up, down, right, left
EIGHT_ACTIONS = np.array([[-1, -1], [1, 1], [-1, 1], [1, -1], [-1, 0], [1, 0], [0, -1], [0, 1]])


class StepStatus(StrEnum):
    """What a transition ended in."""

    OK = "ok"
    DROPPED = "dropped"
    OVERLOADED = "overloaded"
    UNSETTLED = "unsettled"  # did not settle within max_settle_steps (kept, but flagged)


@dataclass(frozen=True)
class MeasurementNoise:
    """Standard deviations of the measurement noise (SI units); zero: exact readings.

    Attributes:
        position: camera noise on every marker coordinate (m).
        angle: servo angle reading noise (rad).
        load: servo load reading noise (N m).
    """

    position: float = 0.0
    angle: float = 0.0
    load: float = 0.0


@dataclass
class Observation:
    """One settled observation of the hand and object.

    Attributes:
        features: (14,) in :data:`FEATURE_NAMES` order (with measurement noise, if any).
        normal_forces: (2,) total normal force of each finger on the object (N).
        command: (2,) commanded servo angles (rad).
    """

    features: np.ndarray
    normal_forces: np.ndarray
    command: np.ndarray

    @property
    def object_position(self) -> np.ndarray:
        return self.features[:2]

    @property
    def distal_distance(self) -> float:
        """Distance between the two distal-link markers (m): the grasp-distance measure."""
        first = FEATURE_NAMES.index("finger1_distal_x")
        second = FEATURE_NAMES.index("finger2_distal_x")
        gap = self.features[first : first + 2] - self.features[second : second + 2]
        return float(np.hypot(*gap))


@dataclass
class StepResult:
    """The outcome of one quasi-static transition."""

    observation: Observation
    status: StepStatus
    settle_steps: int
    reason: str = ""

    @property
    def failed(self) -> bool:
        return self.status in (StepStatus.DROPPED, StepStatus.OVERLOADED)


@dataclass
class HandSimulation:
    """A MuJoCo simulation of the hand holding one cylinder.

    Args:
        diameter: object diameter (m).
        parameters: the hand's parameters.
        noise: measurement noise.
        seed: seeds the measurement noise and the start perturbations.
    """

    diameter: float = 0.020
    parameters: HandParameters = field(default_factory=HandParameters)
    noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    seed: int | None = 0

    def __post_init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(hand_xml(self.parameters, self.diameter))
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(self.seed)
        self.command = np.zeros(2)
        self._object_body = self.model.body("object").id
        self._object_geom = self.model.geom("object").id
        self._finger_of_geom = {}
        for index, finger in enumerate(FINGERS):
            for part in LINKS:
                self._finger_of_geom[self.model.geom(f"{finger}_{part}").id] = index
        self._markers = [
            self.model.site(f"{finger}_{link}_marker").id for finger in FINGERS for link in LINKS
        ]
        self.initial_grasp_distance = float("nan")
        self._force = np.zeros(6)

    # ------------------------------------------------------------------ observation
    def normal_forces(self) -> np.ndarray:
        """Total normal contact force of each finger on the object (N)."""
        forces = np.zeros(2)
        data = self.data
        for i in range(data.ncon):
            contact = data.contact[i]
            pair = (contact.geom1, contact.geom2)
            if self._object_geom not in pair:
                continue
            other = pair[1] if pair[0] == self._object_geom else pair[0]
            finger = self._finger_of_geom.get(other)
            if finger is None:
                continue
            mujoco.mj_contactForce(self.model, data, i, self._force)
            forces[finger] += self._force[0]
        return forces

    def tensions(self) -> np.ndarray:
        """Tendon tensions (N): minus the position actuators' forces."""
        return np.maximum(-self.data.actuator_force.copy(), 0.0)

    def exact_features(self) -> np.ndarray:
        """The 14 features without measurement noise."""
        p = self.parameters
        data = self.data
        tension = self.tensions()
        markers = np.concatenate([data.site_xpos[s][:2] for s in self._markers])
        angles = self.command - tension * p.pulley_radius / p.servo_stiffness
        loads = tension * p.pulley_radius
        return np.concatenate([data.xpos[self._object_body][:2], markers, angles, loads])

    def observe(self) -> Observation:
        """The current observation, measurement noise included."""
        features = self.exact_features()
        noise = self.noise
        if noise.position or noise.angle or noise.load:
            scale = np.r_[
                np.full(10, noise.position), np.full(2, noise.angle), np.full(2, noise.load)
            ]
            features = features + scale * self.rng.standard_normal(14)
        return Observation(features, self.normal_forces(), self.command.copy())

    # ------------------------------------------------------------------ stepping
    def _settle(self) -> tuple[int, bool]:
        """Step until two checks ``settle_window`` steps apart both see every speed below
        ``settle_speed``; returns (steps taken, settled)."""
        p = self.parameters
        model, data = self.model, self.data
        previous_calm = False
        for count in range(p.settle_window, p.max_settle_steps + 1, p.settle_window):
            mujoco.mj_step(model, data, nstep=p.settle_window)
            calm = float(np.abs(data.qvel).max()) < p.settle_speed
            if calm and previous_calm:
                return count, True
            previous_calm = calm
        return p.max_settle_steps, False

    def _move_command(self, target: np.ndarray) -> tuple[int, bool]:
        p = self.parameters
        start = -self.data.ctrl / p.pulley_radius
        for r in range(1, p.ramp_steps + 1):
            self.data.ctrl[:] = -p.pulley_radius * (start + (target - start) * r / p.ramp_steps)
            mujoco.mj_step(self.model, self.data)
        self.command = target.copy()
        steps, settled = self._settle()
        return steps + p.ramp_steps, settled

    def failure(self, observation: Observation) -> tuple[StepStatus, str]:
        """Drop or overload of an observation (exact physics, not the noisy readings)."""
        p = self.parameters
        forces = observation.normal_forces
        position = self.data.xpos[self._object_body][:2]
        if np.any(forces <= 0.0):
            lost = [i + 1 for i in range(2) if forces[i] <= 0.0]
            return StepStatus.DROPPED, f"finger {lost} lost contact with the object"
        held = p.pad_friction * forces.sum()
        weight = p.object_mass * p.gravity
        if held < weight:
            return StepStatus.DROPPED, (
                f"pad friction {held:.3f} N cannot hold the object's weight {weight:.3f} N"
            )
        if abs(position[0]) > 0.1 or not (-0.01 < position[1] < 0.2):
            return StepStatus.DROPPED, "object left the hand's workspace"
        loads = self.tensions() * p.pulley_radius
        if np.any(loads > p.overload_torque):
            return StepStatus.OVERLOADED, (
                f"servo load {loads.max():.4f} N m above the limit {p.overload_torque} N m"
            )
        return StepStatus.OK, ""

    def step(self, gamma: np.ndarray) -> StepResult:
        """One quasi-static transition for ``gamma`` in {-1, 0, 1}^2.

        The commanded angles are clipped to ``[actuator_lower, actuator_upper]``.
        """
        gamma = np.asarray(gamma, dtype=float)
        p = self.parameters
        target = np.clip(self.command + p.actuator_step * gamma, p.actuator_lower, p.actuator_upper)
        steps, settled = self._move_command(target)
        observation = self.observe()
        status, reason = self.failure(observation)
        if status is StepStatus.OK and not settled:
            status, reason = StepStatus.UNSETTLED, f"not settled after {steps} steps"
        return StepResult(observation, status, steps, reason)

    def reset(self, object_offset: np.ndarray | None = None, closing_factor: int = 4) -> StepResult:
        """Open the hand, place the object and close on it until the grasp load is reached.

        Args:
            object_offset: (2,) start offset of the object from ``(0, grasp_height)`` (m).
            closing_factor: the fingers close this many action units per closing step.

        Returns:
            The settled grasp; its status is 'dropped' when the hand closed on nothing.
        """
        p = self.parameters
        mujoco.mj_resetData(self.model, self.data)
        if object_offset is not None:
            self.data.qpos[self.model.joint("object_x").qposadr[0]] = object_offset[0]
            self.data.qpos[self.model.joint("object_y").qposadr[0]] = object_offset[1]
        self.command = np.zeros(2)
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        for _ in range(int(np.ceil(p.actuator_upper / p.actuator_step / closing_factor))):
            self._move_command(self.command + closing_factor * p.actuator_step)
            if np.min(self.tensions() * p.pulley_radius) >= p.grasp_torque:
                break
        observation = self.observe()
        status, reason = self.failure(observation)
        self.initial_grasp_distance = observation.distal_distance
        return StepResult(observation, status, 0, reason)

    # ------------------------------------------------------------------ state
    def snapshot(self) -> dict:
        """Everything needed to restore the simulation's state exactly."""
        return {
            "qpos": self.data.qpos.copy(),
            "qvel": self.data.qvel.copy(),
            "ctrl": self.data.ctrl.copy(),
            "act": self.data.act.copy(),
            "command": self.command.copy(),
            "time": self.data.time,
            "grasp": self.initial_grasp_distance,
        }

    def restore(self, state: dict) -> None:
        self.data.qpos[:] = state["qpos"]
        self.data.qvel[:] = state["qvel"]
        self.data.ctrl[:] = state["ctrl"]
        self.data.act[:] = state["act"]
        self.data.time = state["time"]
        self.command = state["command"].copy()
        self.initial_grasp_distance = state["grasp"]
        mujoco.mj_forward(self.model, self.data)
