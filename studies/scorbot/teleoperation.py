"""Teleoperation through imitation: Kinect skeleton -> 7-DoF human arm -> 5-DoF SCORBOT ER-4u.

The pipeline of Jha & Chiddarwar (``../shared/papers/DIGEST.md`` section D), one function per
step, each tested on its own:

1. :func:`correct_arm`: hand coordinates corrected with the true limb lengths (eq. 1-2);
2. :class:`HumanArmTracker`: incremental damped-least-squares IK of the human arm, limits held;
   :func:`screen_frames` runs steps 1-2 over a stream and gives every frame a reason;
3. :func:`fit_hand_trajectory`: least-squares B-spline of the hand path (NURBS, unit weights);
4. :class:`WorkspaceMap`: ``P_R = R_HR P_HA``, from the two arms' geometry;
5. :class:`~wellposed.studies.scorbot.mapping.FastFrameMapper`: the per-frame constrained
   joint-space mapping (declared as ``scorbot/frame_mapping``), OSQP warm-started;
6. :func:`check_frame`: singularity and feasibility checks; rejected frames keep a reason.

:func:`run_demonstration` strings them together for one stream (``method="qp"``, ours, or
``"baseline"``, the paper's undamped pseudo-inverse IK from
:mod:`wellposed.studies.scorbot.baseline`). Reproduction (step 7) and metrics (step 8) are in
:mod:`wellposed.studies.scorbot.execution` and :mod:`wellposed.studies.scorbot.metrics`.

Frames and units: Kinect frame ``K`` and shoulder frame ``S`` as in
:mod:`wellposed.models.scorbot.kinect`; the robot base frame ``R`` as in
:mod:`wellposed.models.scorbot.robot`. SI units throughout (m, rad, s); mm only in reports.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import BSpline, make_lsq_spline

from wellposed.models.scorbot import robot as sb
from wellposed.models.scorbot.human_arm import HumanArm
from wellposed.models.scorbot.kinect import K_R_S, SkeletonStream
from wellposed.models.scorbot.robot import Scorbot
from wellposed.problems.scorbot import MappingSettings
from wellposed.studies.scorbot.mapping import FastFrameMapper, MappingSolution
from wellposed.studies.scorbot.timestamps import repair_timestamps

# Reasons a Kinect frame is not used (step 1-2) and a mapped point is not executed (step 6).
ACCEPTED = "accepted"
SECONDARY_DAMPING = 0.1  # rad, damping of the held-orientation task near wrist limits
EXECUTED = "executed"
OUTSIDE_WORKSPACE = "outside_workspace"
TIME_STREAK = 3  # consecutive time jumps that make a clock reset or a pause, not a glitch
SAMPLES_PER_COEFFICIENT = 1.5  # a smoothing fit: at most two spline coefficients per 3 samples


@dataclass(frozen=True)
class PipelineSettings:
    """Every tunable of the pipeline, with the reason for its value.

    Attributes:
        mapping: weights and margins of the per-frame problem (step 5).
        map_rate: mapped points per second [Hz]; 10 Hz keeps about a third of the 30 fps
            Kinect frames, the paper's ratio of mapped to sampled points (Table 6).
        spline_degree: 3 (cubic: continuous accelerations for the robot).
        knot_spacing: time between interior knots [s]; 0.25 s passes the 0.5-2 Hz content of
            human reaches and averages about 7 noisy frames per knot span.
        max_hand_speed: frames implying a faster hand are outliers [m/s] (reaches: < 1.5).
        bone_tolerance: measured limb lengths off by more than this fraction are tracking
            failures (the drift of a working tracker stays within about 10 %).
        human_ik_iterations / human_ik_damping / elbow_weight / orientation_gain: the
            incremental human-arm IK (iterations per frame, DLS damping, weight of the elbow
            task, fraction of the held-orientation error corrected per iteration).
        human_ik_tolerance: hand error [m] above which a frame is not anatomically followed.
        position_tolerance: executed only if the tool is this close to the mapped point [m].
        pitch_tolerance: and its approach pitch this close to the mapped pitch [rad].
        roll_tolerance: and its roll this close [rad].
        singular_value_threshold: smallest singular value of the task Jacobian (orientation
            rows times the tool length) below which a configuration is singular [m/rad].
        sqp_iterations: linearisations per mapped point (step 5).
        orientation: ``"hold"`` (default): the mapped approach pitch and roll stay those of
            the robot's start pose, since the skeleton carries no hand orientation;
            ``"follow"``: they follow the human model's hand-pitch and supination changes
            since the start (the paper's ``(O'_H)_i - (O'_H)_{i-1}``), which with three
            tracked points mostly reflect how the IK resolves the arm's redundancy.
        fit: ``"offline"``: one spline over the whole demonstration (section 4.3's offline
            mode); ``"window"``: causal, at each mapped point a spline over the accepted
            frames of the last ``window`` seconds, evaluated at its end (teleoperation:
            no look-ahead; its time counts in the per-point latency).
        window: length of the causal window [s].
        max_time_jump: a time stamp this far [s] from the last accepted one is a glitch or a
            clock reset (offline: :func:`~wellposed.studies.scorbot.timestamps.repair_timestamps`;
            causal: ``time_jump`` until :data:`TIME_STREAK` such frames in a row re-anchor).
    """

    mapping: MappingSettings = field(default_factory=MappingSettings)
    map_rate: float = 10.0
    spline_degree: int = 3
    knot_spacing: float = 0.25
    max_hand_speed: float = 2.0
    bone_tolerance: float = 0.35
    human_ik_iterations: int = 3
    human_ik_damping: float = 0.01
    elbow_weight: float = 0.5
    orientation_gain: float = 0.5
    human_ik_tolerance: float = 0.02
    position_tolerance: float = 0.003
    pitch_tolerance: float = math.radians(15.0)
    roll_tolerance: float = math.radians(10.0)
    singular_value_threshold: float = 0.005
    sqp_iterations: int = 3
    orientation: str = "hold"
    fit: str = "offline"
    window: float = 1.0
    max_time_jump: float = 1.0


# ---------------------------------------------------------------------- step 1
def correct_arm(
    shoulder: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    upper_arm: float,
    forearm: float,
    convention: str = "consistent",
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1-2: elbow and hand moved along the measured limb directions to the true lengths.

    ``convention="consistent"`` uses unit vectors pointing down the arm,
    ``N_SE = (EC - SC) / |EC - SC|`` and ``N_EH = (HC - EC) / |HC - EC|``, so that
    ``EC' = SC + N_SE L_U`` and ``HC' = EC' + N_EH L_F`` keep every limb's direction.
    ``"as_printed"`` uses the paper's printed ``(SC - EC)`` and ``(EC - HC)``, which put the
    corrected elbow behind the shoulder (kept to show, in the tests, why it is wrong).

    Args:
        shoulder, elbow, hand: positions (N, 3) or (3,) [m], any common frame.
        upper_arm, forearm: the demonstrator's true limb lengths [m].

    Returns:
        ``(elbow_corrected, hand_corrected)``; rows with a missing joint or a zero-length
        limb are NaN.
    """
    if convention not in ("consistent", "as_printed"):
        raise ValueError(f"convention must be 'consistent' or 'as_printed', got {convention!r}")
    shoulder, elbow, hand = (
        np.atleast_2d(np.asarray(a, dtype=float)) for a in (shoulder, elbow, hand)
    )
    sign = 1.0 if convention == "consistent" else -1.0
    upper = sign * (elbow - shoulder)
    lower = sign * (hand - elbow)
    with np.errstate(invalid="ignore", divide="ignore"):
        n_se = upper / np.linalg.norm(upper, axis=1, keepdims=True)
        n_eh = lower / np.linalg.norm(lower, axis=1, keepdims=True)
    elbow_c = shoulder + n_se * upper_arm
    hand_c = elbow_c + n_eh * forearm
    bad = ~np.isfinite(elbow_c).all(axis=1) | ~np.isfinite(hand_c).all(axis=1)
    elbow_c[bad] = np.nan
    hand_c[bad] = np.nan
    return elbow_c, hand_c


# ---------------------------------------------------------------------- step 2
class HumanArmTracker:
    """Incremental IK of the human arm: ``dq = J^+ d_eps`` (damped), joint limits held.

    The primary task stacks the hand position error (the pose error between the corrected
    hand and the model's hand) and the elbow position error (weighted: it fixes the swivel
    the hand alone leaves free); the secondary task holds the hand orientation of the start
    (the skeleton carries no hand orientation: the paper's ``(O'_H)_i - (O'_H)_{i-1}`` term)
    in the primary task's null space. Joint limits are respected by clamping.
    """

    def __init__(self, arm: HumanArm, settings: PipelineSettings | None = None):
        self.arm = arm
        self.settings = settings or PipelineSettings()
        self.q: np.ndarray | None = None
        self.hold: np.ndarray | None = None

    def start(
        self,
        hand: np.ndarray,
        elbow: np.ndarray,
        q_guess: np.ndarray | None = None,
        iterations: int = 60,
    ) -> float:
        """Calibrate the home posture (known a priori in the paper) from one good frame.

        Returns:
            The remaining hand error [m].
        """
        q = np.radians([30.0, 10.0, 0.0, 60.0, -90.0, 0.0, 0.0]) if q_guess is None else q_guess
        self.q = np.clip(np.asarray(q, dtype=float), self.arm.lower, self.arm.upper)
        self.hold = None
        error = math.inf
        for _ in range(iterations):
            error = self.step(hand, elbow, iterations=1)
        self.hold = self.arm.forward_kinematics(self.q)[:3, :3]
        return error

    def step(self, hand: np.ndarray, elbow: np.ndarray, iterations: int | None = None) -> float:
        """Move ``q`` toward the targets (shoulder frame, m); returns the hand error [m].

        Task priority: the hand and elbow positions first, by damped least squares; the held
        hand orientation second, in the null space of the first (so it never pulls the hand
        away from its target). Joints that would leave their range are clamped on their
        limits, their motion taken out of the error, and the step re-solved without them.
        """
        if self.q is None:
            raise RuntimeError("call start() with the first good frame before step()")
        s, arm = self.settings, self.arm
        damping = s.human_ik_damping**2
        for _ in range(iterations or s.human_ik_iterations):
            (pose, elbow_pose), (jacobian_hand, jacobian_elbow) = arm.poses_and_jacobians(
                self.q, ("tool", "link3")
            )
            primary_error = np.concatenate(
                [hand - pose[:3, 3], s.elbow_weight * (elbow - elbow_pose[:3, 3])]
            )
            primary = np.vstack([jacobian_hand[:3], s.elbow_weight * jacobian_elbow[:3]])
            secondary_error = (
                np.zeros(3)
                if self.hold is None
                else s.orientation_gain * pin.log3(self.hold @ pose[:3, :3].T)
            )
            secondary = jacobian_hand[3:]
            q, free = self.q.copy(), np.ones(arm.dof, dtype=bool)
            step = np.zeros(arm.dof)
            for _ in range(arm.dof):
                j1, j2 = primary[:, free], secondary[:, free]
                # one SVD gives both: the damped inverse j1^T (j1 j1^T + d I)^-1 is
                # V diag(s / (s^2 + d)) U^T, and the exact null-space projector I - V_r V_r^T
                # keeps the directions pinv(j1, rcond=1e-6) would
                u, sigma, vt = np.linalg.svd(j1, full_matrices=False)
                first = vt.T @ ((sigma / (sigma**2 + damping)) * (u.T @ primary_error))
                kept = vt[sigma > 1e-6 * sigma.max(initial=0.0)]
                null = np.eye(j1.shape[1]) - kept.T @ kept
                projected = j2 @ null
                second = projected.T @ np.linalg.solve(
                    projected @ projected.T + SECONDARY_DAMPING**2 * np.eye(3),
                    secondary_error - j2 @ first,
                )
                step = np.zeros(arm.dof)
                step[free] = first + null @ second
                proposal = q + step
                outside = free & ((proposal < arm.lower) | (proposal > arm.upper))
                if not outside.any():
                    break
                # clamp those joints on their limits, take their motion out of the errors
                clamped = np.clip(proposal[outside], arm.lower[outside], arm.upper[outside])
                moved = clamped - q[outside]
                primary_error = primary_error - primary[:, outside] @ moved
                secondary_error = secondary_error - secondary[:, outside] @ moved
                q[outside] = clamped
                free &= ~outside
            self.q = np.clip(q + step, arm.lower, arm.upper)
        return float(np.linalg.norm(hand - arm.hand_position(self.q)))


@dataclass
class ScreenedStream:
    """Steps 1-2 over a stream: what became of every frame, and the accepted hand path.

    Attributes:
        reasons: per frame of the stream (arrival order): ``"accepted"`` or why not.
        time: accepted time stamps, increasing [s].
        hand: accepted hand positions in ``S`` from the human model's FK [m] (M, 3).
        measured_hand: the corrected measured hands at the same frames [m] (M, 3).
        q: human arm joint values at the accepted frames (M, 7).
        rows: stream rows of the accepted frames.
        hand_pitch: elevation of the model hand's axis above the horizontal [rad] (M,).
    """

    reasons: list[str]
    time: np.ndarray
    hand: np.ndarray
    measured_hand: np.ndarray
    q: np.ndarray
    rows: np.ndarray
    hand_pitch: np.ndarray

    @property
    def supination(self) -> np.ndarray:
        """Forearm supination of the human model [rad] (M,)."""
        return self.q[:, 4]

    @property
    def counts(self) -> dict[str, int]:
        return dict(Counter(self.reasons))


def _to_shoulder_frame(point_k: np.ndarray, shoulder_k: np.ndarray) -> np.ndarray:
    return (point_k - shoulder_k) @ K_R_S


def screen_frames(
    stream: SkeletonStream,
    arm: HumanArm,
    settings: PipelineSettings | None = None,
    time_gate: bool = True,
) -> ScreenedStream:
    """Steps 1-2 frame by frame, as they arrive; every frame gets a reason.

    Reasons: ``missing_joint`` (NaN), ``missing_time``, ``out_of_order`` (time stamp not after
    the last accepted one: late frames are useless in real time), ``time_jump`` (with
    ``time_gate``: more than ``max_time_jump`` from the previous stamp, either way; after
    :data:`TIME_STREAK` in a row the clock is taken to have been reset or paused, and the
    stamps from there on are re-anchored to continue after the last accepted frame, so one
    glitch never costs the rest of the stream), ``bone_length`` (a measured
    limb off by more than ``bone_tolerance``), ``outlier`` (the corrected hand would move
    faster than ``max_hand_speed``), ``anatomy`` (the human model cannot follow within
    ``human_ik_tolerance``), else ``accepted``. Six outliers in a row re-anchor the gate (the
    person really moved, or the gate had locked onto a bad frame).
    """
    settings = settings or PipelineSettings()
    tracker = HumanArmTracker(arm, settings)
    reasons: list[str] = []
    times, hands, measured, qs, rows, pitches = [], [], [], [], [], []
    last_time, last_hand, streak = -math.inf, None, 0
    offset, jumps, period, last_seen = 0.0, 0, 1.0 / 30.0, math.nan
    for row in range(len(stream)):
        stamp = stream.time[row] + offset
        shoulder, elbow, hand = stream.shoulder[row], stream.elbow[row], stream.hand[row]
        if not math.isfinite(stamp):
            reasons.append("missing_time")
            continue
        # the gate compares with the last stamp seen (not the last accepted frame), so a long
        # occlusion or a run of rejected frames is not taken for a jump of the clock
        if time_gate and abs(stamp - last_seen) > settings.max_time_jump:
            jumps += 1
            if jumps < TIME_STREAK:
                reasons.append("time_jump")
                continue
            offset += last_seen + period - stamp  # re-anchor: continue after the last frame
            stamp = last_seen + period
        if 0 < stamp - last_seen:  # the frame period, from consecutive stamps
            period = stamp - last_seen
        jumps, last_seen = 0, stamp
        if not (
            np.isfinite(shoulder).all() and np.isfinite(elbow).all() and np.isfinite(hand).all()
        ):
            reasons.append("missing_joint")
            continue
        if stamp <= last_time:
            reasons.append("out_of_order")
            continue
        upper = np.linalg.norm(elbow - shoulder) / arm.upper_arm
        fore = np.linalg.norm(hand - elbow) / arm.forearm
        if abs(upper - 1) > settings.bone_tolerance or abs(fore - 1) > settings.bone_tolerance:
            reasons.append("bone_length")
            continue
        elbow_c, hand_c = correct_arm(shoulder, elbow, hand, arm.upper_arm, arm.forearm)
        hand_s = _to_shoulder_frame(hand_c[0], shoulder)
        elbow_s = _to_shoulder_frame(elbow_c[0], shoulder)
        if last_hand is not None:
            speed = np.linalg.norm(hand_s - last_hand) / (stamp - last_time)
            if speed > settings.max_hand_speed and streak < 6:
                reasons.append("outlier")
                streak += 1
                continue
        if tracker.q is None:
            error = tracker.start(hand_s, elbow_s)
        else:
            error = tracker.step(hand_s, elbow_s)
        streak = 0
        if error > settings.human_ik_tolerance:
            reasons.append("anatomy")
            last_time, last_hand = stamp, hand_s
            continue
        reasons.append(ACCEPTED)
        last_time, last_hand = stamp, hand_s
        times.append(stamp)
        pose = arm.forward_kinematics(tracker.q)
        hands.append(pose[:3, 3])
        pitches.append(math.asin(float(np.clip(pose[2, 0], -1.0, 1.0))))
        measured.append(hand_s)
        qs.append(tracker.q.copy())
        rows.append(row)
    shape = (0, 3)
    return ScreenedStream(
        reasons,
        np.array(times, dtype=float),
        np.array(hands, dtype=float).reshape(-1, 3) if hands else np.zeros(shape),
        np.array(measured, dtype=float).reshape(-1, 3) if measured else np.zeros(shape),
        np.array(qs, dtype=float).reshape(-1, 7) if qs else np.zeros((0, 7)),
        np.array(rows, dtype=int),
        np.array(pitches, dtype=float),
    )


# ---------------------------------------------------------------------- step 3
@dataclass
class HandTrajectory:
    """A least-squares B-spline of the hand path (a NURBS curve with unit weights).

    Attributes:
        spline: the vector-valued ``scipy.interpolate.BSpline`` of time.
        start, end: its time span [s].
        residual_rms: RMS residual of the fitted samples, per channel (channel units).
    """

    spline: BSpline
    start: float
    end: float
    residual_rms: np.ndarray

    @property
    def position_residual_rms(self) -> float:
        """RMS distance of the samples from the curve in the first three channels [m]."""
        return float(np.sqrt(np.sum(self.residual_rms[:3] ** 2)))

    @property
    def degree(self) -> int:
        return int(self.spline.k)

    @property
    def control_points(self) -> np.ndarray:
        return np.asarray(self.spline.c)

    @property
    def knots(self) -> np.ndarray:
        return np.asarray(self.spline.t)

    def __call__(self, times: np.ndarray) -> np.ndarray:
        """Values at ``times`` (clipped to the span): (len(times), channels)."""
        return self.spline(np.clip(np.asarray(times, dtype=float), self.start, self.end))


def smoothing_samples(degree: int) -> int:
    """Fewest samples a smoothing fit of ``degree`` takes (1.5 per coefficient)."""
    return math.ceil(SAMPLES_PER_COEFFICIENT * (degree + 1))


def fit_hand_trajectory(
    times: np.ndarray, points: np.ndarray, degree: int = 3, knot_spacing: float = 0.25
) -> HandTrajectory:
    """Least-squares B-spline through ``points`` (N, d) at ``times`` (N,), increasing.

    The knot vector is clamped (``degree + 1`` copies at both ends) and non-uniform: interior
    knots at quantiles of the sample times, one per ``knot_spacing`` seconds, so every knot
    span holds samples even across dropped or occluded stretches (Schoenberg-Whitney). The
    NURBS weights of eq. 3 are all 1: rational weights add nothing to a least-squares fit of
    a path in time. It is always a smoothing fit: a stream too sparse for ``knot_spacing``
    (or too short) gets fewer knots, at most one coefficient per
    :data:`SAMPLES_PER_COEFFICIENT` samples (two per three), never an interpolation with as
    many coefficients as samples (which follows the noise and swings far out between sparse
    samples).

    Raises:
        ValueError: fewer than :func:`smoothing_samples` samples (too few for a smoothing
            fit) or times not increasing.
    """
    times = np.asarray(times, dtype=float)
    points = np.asarray(points, dtype=float).reshape(times.size, -1)
    needed = smoothing_samples(degree)
    if times.size < needed:
        raise ValueError(
            f"a smoothing degree-{degree} fit needs at least {needed} samples, got {times.size}"
        )
    if np.any(np.diff(times) <= 0):
        raise ValueError("sample times must be strictly increasing")
    duration = times[-1] - times[0]
    most = int(times.size / SAMPLES_PER_COEFFICIENT) - degree - 1  # interior knots allowed
    interior = max(0, min(int(duration / knot_spacing) - 1, most))
    while True:
        quantiles = np.linspace(0, 1, interior + 2)[1:-1]
        inner = np.quantile(times, quantiles) if interior else np.zeros(0)
        knots = np.concatenate([[times[0]] * (degree + 1), inner, [times[-1]] * (degree + 1)])
        try:
            spline = make_lsq_spline(times, points, knots, k=degree)
            break
        except (np.linalg.LinAlgError, ValueError):
            if interior == 0:
                raise
            interior -= 1
    residual = np.sqrt(np.mean((spline(times) - points) ** 2, axis=0))
    return HandTrajectory(spline, float(times[0]), float(times[-1]), residual)


# ---------------------------------------------------------------------- step 4
@dataclass(frozen=True)
class WorkspaceMap:
    """``P_R = R_HR P_HA``: ``p_R = scale * rotation @ (p_S - human_origin) + robot_origin``.

    The scale is the ratio of the two arms' reaches (robot: shoulder axis to tool tip,
    ``a2 + a3 + d5``; human: ``upper_arm + forearm``), the rotation aligns the shoulder frame
    with the robot base frame (both x forward, z up: the demonstrator faces the robot's
    working direction), and the origins pair the demonstrator's calibrated start hand with
    the robot's start tool position, so the robot starts where it stands (section 4.2).
    """

    scale: float
    rotation: np.ndarray
    human_origin: np.ndarray
    robot_origin: np.ndarray

    @classmethod
    def from_arms(
        cls,
        human: HumanArm,
        robot: Scorbot,
        human_start: np.ndarray,
        robot_start: np.ndarray,
        yaw: float = 0.0,
    ) -> WorkspaceMap:
        """The map for two arms, a start pairing, and a yaw of ``S`` about the robot's z."""
        scale = (sb.A2 + sb.A3 + sb.D5) / human.reach
        c, s = math.cos(yaw), math.sin(yaw)
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return cls(scale, rotation, np.asarray(human_start, float), np.asarray(robot_start, float))

    @property
    def matrix(self) -> np.ndarray:
        """The homogeneous ``R_HR`` (4x4, with the scale in its upper-left block)."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.scale * self.rotation
        matrix[:3, 3] = self.robot_origin - self.scale * self.rotation @ self.human_origin
        return matrix

    def apply(self, points_s: np.ndarray) -> np.ndarray:
        """Shoulder-frame points (N, 3) or (3,) to robot-frame points."""
        points = np.asarray(points_s, dtype=float)
        return (points - self.human_origin) @ (self.scale * self.rotation).T + self.robot_origin

    def inverse(self, points_r: np.ndarray) -> np.ndarray:
        """Robot-frame points back to the shoulder frame (where the demonstrator aims)."""
        points = np.asarray(points_r, dtype=float)
        return (points - self.robot_origin) @ self.rotation / self.scale + self.human_origin


# ---------------------------------------------------------------------- step 6
def check_frame(
    robot: Scorbot,
    theta: np.ndarray,
    target: np.ndarray,
    settings: PipelineSettings,
    active: list[str] | None = None,
) -> tuple[bool, str]:
    """Singularity check, then feasibility (limits, reach within tolerance), with a reason.

    Returns:
        ``(executed, reason)``: ``"executed"``, or ``"singular"``, ``"joint_limit"``,
        ``"joint_speed"``, ``"singularity_margin"``, ``"out_of_reach"``, ``"orientation"``.
    """
    if not np.isfinite(theta).all():
        return False, "not_finite"
    if robot.smallest_singular_value(theta) < settings.singular_value_threshold:
        return False, "singular"
    if not robot.within_limits(theta, 1e-9):
        return False, "joint_limit"
    reached = robot.task_vector(theta)
    position_error = float(np.linalg.norm(reached[:3] - target[:3]))
    pitch_error = abs(reached[3] - target[3])
    roll_error = abs(reached[4] - target[4])
    if (
        position_error <= settings.position_tolerance
        and pitch_error <= (settings.pitch_tolerance)
        and roll_error <= settings.roll_tolerance
    ):
        return True, EXECUTED
    for name in ("joint_speed", "joint_limit", "elbow_margin", "radial_margin"):
        if active and name in active:
            return False, "singularity_margin" if name.endswith("margin") else name
    if position_error > settings.position_tolerance:
        return False, "out_of_reach"
    return False, "orientation"


# ---------------------------------------------------------------------- the whole stream
@dataclass
class DemonstrationRun:
    """Everything one demonstration produced (steps 1-6) for one method.

    Attributes:
        method: ``"qp"`` (ours) or ``"baseline"``.
        screened: steps 1-2 (frame reasons, accepted hand path).
        trajectory: step 3's spline of ``[hand x, y, z (S), hand pitch, supination]`` (None
            when too few frames were accepted).
        map: step 4's workspace map.
        times: mapped time grid [s] (M,).
        targets: mapped task poses ``[x, y, z, pitch, roll]`` in the robot frame (M, 5).
        theta: joint values commanded at each mapped point (M, 5).
        executed: whether each mapped point was executed (M,).
        reasons: why each mapped point was or was not executed.
        latency: per mapped point, seconds spent in steps 5-6 (M,), plus the causal fit of
            steps 3-4 when ``settings.fit == "window"``.
        start_note: what was done to the robot's start pose (``""``, or why it changed).
        note: what was done to the stream's time stamps (clock resets, pauses), or why no
            trajectory was fitted (``""`` when nothing needs saying).
    """

    method: str
    screened: ScreenedStream
    trajectory: HandTrajectory | None
    map: WorkspaceMap
    times: np.ndarray
    targets: np.ndarray
    theta: np.ndarray
    executed: np.ndarray
    reasons: list[str]
    latency: np.ndarray
    start_note: str = ""
    note: str = ""

    @property
    def sampled(self) -> int:
        return len(self.screened.reasons)

    @property
    def mapped(self) -> int:
        return int(self.times.size)

    @property
    def executed_count(self) -> int:
        return int(np.count_nonzero(self.executed))

    @property
    def execution_rate(self) -> float:
        return self.executed_count / self.mapped if self.mapped else 0.0

    def reason_counts(self) -> dict[str, int]:
        return dict(Counter(self.reasons))


def _task_targets(values, first, workspace, settings, start_pitch, start_roll) -> np.ndarray:
    """Channels ``[hand (S), hand pitch, supination]`` (M, 5) -> robot task poses (M, 5)."""
    positions = workspace.apply(values[:, :3])
    pitch = np.full(values.shape[0], start_pitch)
    roll = np.full(values.shape[0], start_roll)
    if settings.orientation == "follow":
        pitch = pitch + (values[:, 3] - first[3])
        roll = roll + (values[:, 4] - first[4])
    elif settings.orientation != "hold":
        raise ValueError(f"orientation must be 'hold' or 'follow', got {settings.orientation!r}")
    return np.column_stack([positions, pitch, roll])


def mapped_targets(
    trajectory: HandTrajectory,
    workspace: WorkspaceMap,
    settings: PipelineSettings,
    start_pitch: float,
    start_roll: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Step 3 sampled at ``map_rate`` and mapped by step 4: times (M,), task poses (M, 5).

    The trajectory's channels are the hand position in ``S`` (3), the hand-axis pitch and the
    forearm supination. The robot's pitch and roll are its start values, plus (with
    ``orientation="follow"``) the changes of the last two channels since the start.
    """
    step = 1.0 / settings.map_rate
    times = np.arange(trajectory.start, trajectory.end + 1e-9, step)
    values = trajectory(times)
    first = trajectory(np.array([trajectory.start]))[0]
    return times, _task_targets(values, first, workspace, settings, start_pitch, start_roll)


def streaming_targets(
    screened: ScreenedStream,
    workspace: WorkspaceMap,
    settings: PipelineSettings,
    start_pitch: float,
    start_roll: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Causal steps 3-4: at each mapped time a spline over the last ``window`` seconds.

    Returns:
        times (M,), task poses (M, 5), and the seconds each fit took (M,). With fewer than
        :func:`smoothing_samples` frames in the window (too few for a smoothing fit) the
        newest accepted frame is used as is.
    """
    channels = np.column_stack([screened.hand, screened.hand_pitch, screened.supination])
    step = 1.0 / settings.map_rate
    times = np.arange(screened.time[0], screened.time[-1] + 1e-9, step)
    values = np.empty((times.size, channels.shape[1]))
    seconds = np.empty(times.size)
    for index, now in enumerate(times):
        started = time.perf_counter()
        inside = np.flatnonzero(
            (screened.time <= now + 1e-12) & (screened.time >= now - settings.window)
        )
        if inside.size >= smoothing_samples(settings.spline_degree):
            fit = fit_hand_trajectory(
                screened.time[inside],
                channels[inside],
                settings.spline_degree,
                settings.knot_spacing,
            )
            values[index] = fit(np.array([now]))[0]
        else:
            newest = np.searchsorted(screened.time, now + 1e-12) - 1
            values[index] = channels[max(newest, 0)]
        seconds[index] = time.perf_counter() - started
    targets = _task_targets(values, values[0], workspace, settings, start_pitch, start_roll)
    return times, targets, seconds


def prepare_start(
    robot: Scorbot, theta_start: np.ndarray, settings: PipelineSettings | None = None
) -> tuple[np.ndarray, str]:
    """A usable start pose: finite and inside the limits, with a note of what was done
    (singular by ``settings.singular_value_threshold``)."""
    settings = settings or PipelineSettings()
    theta = np.asarray(theta_start, dtype=float)
    if not np.isfinite(theta).all():
        raise ValueError("the robot start pose has non-finite joint values")
    notes = []
    if not robot.within_limits(theta):
        theta = np.clip(theta, robot.lower, robot.upper)
        notes.append("start pose outside the joint limits: clipped onto them")
    elif np.any(np.isclose(theta, robot.lower) | np.isclose(theta, robot.upper)):
        notes.append("start pose at a joint limit")
    if robot.smallest_singular_value(theta) < settings.singular_value_threshold:
        notes.append("start pose singular")
    return theta, "; ".join(notes)


def screen_stream(
    stream: SkeletonStream, human: HumanArm, settings: PipelineSettings
) -> tuple[ScreenedStream, list[str]]:
    """Steps 1-2 as the fit mode needs them, with reasons per stream row (arrival order).

    Offline, the time stamps are repaired first
    (:func:`~wellposed.studies.scorbot.timestamps.repair_timestamps`: sorted, duplicates
    merged, isolated glitches rejected, clock resets re-joined) and the frames screened in
    time order; causally (``fit="window"``) they are screened as they arrive, with the time
    gate of :func:`screen_frames`. Returns the screened stream and notes on the stamps.
    """
    if settings.fit != "offline":
        return screen_frames(stream, human, settings), []
    repair = repair_timestamps(stream, settings.max_time_jump)
    screened = screen_frames(repair.apply(stream), human, settings, time_gate=False)
    reasons = [""] * len(stream)
    for position, row in enumerate(repair.rows):
        reasons[row] = screened.reasons[position]
    for row, reason in repair.rejected.items():
        reasons[row] = reason
    screened.reasons = reasons
    screened.rows = repair.rows[screened.rows]
    return screened, list(repair.notes)


def run_demonstration(
    stream: SkeletonStream,
    theta_start: np.ndarray,
    human: HumanArm,
    robot: Scorbot,
    settings: PipelineSettings | None = None,
    method: str = "qp",
    workspace: WorkspaceMap | None = None,
    mapper: FastFrameMapper | None = None,
) -> DemonstrationRun:
    """Steps 1-6 for one stream and one method, every frame and mapped point with a reason.

    Args:
        stream: the Kinect stream (any order, any damage).
        theta_start: the robot's joint values at the start.
        human: the demonstrator's arm model (true limb lengths).
        robot: the SCORBOT model.
        settings: pipeline settings.
        method: ``"qp"`` (constrained per-frame mapping) or ``"baseline"`` (paper's IK).
        workspace: the workspace map; by default paired at the first accepted hand.
        mapper: a reusable :class:`FastFrameMapper` (set up once; warm-started).
    """
    from wellposed.studies.scorbot.baseline import BaselineMapper

    settings = settings or PipelineSettings()
    if method not in ("qp", "baseline"):
        raise ValueError(f"method must be 'qp' or 'baseline', got {method!r}")
    theta, start_note = prepare_start(robot, theta_start, settings)
    screened, notes = screen_stream(stream, human, settings)
    empty = np.zeros((0, 5))
    needed = smoothing_samples(settings.spline_degree)
    if screened.time.size < needed:
        workspace = workspace or WorkspaceMap(1.0, np.eye(3), np.zeros(3), np.zeros(3))
        notes.append(
            f"no trajectory: {screened.time.size} accepted frames, a smoothing degree-"
            f"{settings.spline_degree} fit needs {needed}"
        )
        return DemonstrationRun(
            method,
            screened,
            None,
            workspace,
            np.zeros(0),
            empty,
            empty,
            np.zeros(0, bool),
            [],
            np.zeros(0),
            start_note,
            "; ".join(notes),
        )
    channels = np.column_stack([screened.hand, screened.hand_pitch, screened.supination])
    trajectory = fit_hand_trajectory(
        screened.time, channels, settings.spline_degree, settings.knot_spacing
    )
    if workspace is None:
        first = trajectory(np.array([trajectory.start]))[0, :3]
        workspace = WorkspaceMap.from_arms(human, robot, first, robot.position(theta))
    if settings.fit == "offline":
        times, targets = mapped_targets(
            trajectory, workspace, settings, robot.pitch(theta), float(theta[4])
        )
        fit_seconds = np.zeros(times.size)
    elif settings.fit == "window":
        times, targets, fit_seconds = streaming_targets(
            screened, workspace, settings, robot.pitch(theta), float(theta[4])
        )
    else:
        raise ValueError(f"fit must be 'offline' or 'window', got {settings.fit!r}")
    if method == "qp":
        solver = mapper or FastFrameMapper(robot, settings.mapping, settings.sqp_iterations)
    else:
        solver = BaselineMapper(robot, settings)
    count = times.size
    thetas = np.empty((count, 5))
    executed = np.zeros(count, dtype=bool)
    reasons: list[str] = []
    latency = np.empty(count)
    dt = 1.0 / settings.map_rate
    for index in range(count):
        started = time.perf_counter()
        outside = robot.workspace_violation(targets[index, :3])
        if outside:  # never sent to the robot: held where it is, with the reason
            ok, reason = False, OUTSIDE_WORKSPACE
        elif method == "qp":
            solution: MappingSolution = solver.solve(targets[index], theta, dt)
            ok, reason = check_frame(
                robot, solution.theta, targets[index], settings, solution.active
            )
            if solution.status != "solved":
                ok, reason = False, f"solver_{solution.status.replace(' ', '_')}"
            theta = solution.theta  # always safe: within limits, speed and margins
        else:
            theta, ok, reason = solver.solve(targets[index], theta, dt)
        latency[index] = time.perf_counter() - started + fit_seconds[index]
        thetas[index] = theta
        executed[index] = ok
        reasons.append(reason)
    return DemonstrationRun(
        method,
        screened,
        trajectory,
        workspace,
        times,
        targets,
        thetas,
        executed,
        reasons,
        latency,
        start_note,
        "; ".join(notes),
    )


__all__ = [
    "DemonstrationRun",
    "HandTrajectory",
    "HumanArmTracker",
    "PipelineSettings",
    "ScreenedStream",
    "WorkspaceMap",
    "check_frame",
    "correct_arm",
    "fit_hand_trajectory",
    "mapped_targets",
    "prepare_start",
    "run_demonstration",
    "screen_frames",
    "screen_stream",
    "streaming_targets",
]
