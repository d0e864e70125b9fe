"""Grasp execution in physics: pre-grasp, straight approach, close, lift, hold, and the verdict.

Stage: ranked Grasps + a settled Scene -> ExecutionResult. Everything moves by physics at the
model's timestep: the arm's position servos track joint targets interpolated from the IK plan
(benchmark.execution.ik), the 2F-85 closes with its own actuator, the object is never moved by hand.

Success criterion (SUCCESS_CRITERION below is the text for the README): after the hold, the
object's centre of mass is at least `success_height_m` above where it was before the trial and the
object touches at least one pad geom of each finger.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, Protocol

import mujoco
import numpy as np

from assets.kinova_gen3.robot import (
    GRIPPER_ACTUATOR,
    GRIPPER_CTRL_CLOSED,
    GRIPPER_PREFIX,
    LEFT_PADS,
    RIGHT_PADS,
    arm_actuator_ids,
    arm_dof_adr,
    arm_qpos_adr,
    gripper_dof_adr,
)
from benchmark.execution.ik import GraspIk, GraspPlan, IkConfig, Infeasible
from benchmark.sim.rendering import make_renderer
from benchmark.sim.scene import Scene
from grasping.grasp import Grasp

FailureReason = Literal["infeasible", "pushed", "missed", "slipped", "unstable"]


SUCCESS_CRITERION = (
    "A trial succeeds when, after lifting the grasp 15 cm and holding still for 1 s, the "
    "object's centre of mass is at least 10 cm above its height before the trial AND the object "
    "touches a finger pad of each of the two fingers (geoms gripper/left_pad1|2 and "
    "gripper/right_pad1|2). A failed trial gets the first reason that applies: `unstable` (NaN "
    "state, a MuJoCo bad-qpos/qvel/qacc/ctrl warning, or any joint faster than 100 m/s or "
    "rad/s at any time), `infeasible` (no candidate passed the IK check; the robot did not "
    "move), `pushed` (the object moved more than 2 cm before the fingers started closing), "
    "`missed` (after closing, the object is not squeezed by a pad of each finger: a pad contact "
    "with its normal within 45 deg of the closing axis), `slipped` "
    "(held after closing, lost during lift or hold). Lift and hold end early once the object "
    "has touched no robot geom for 0.1 s: it has left the hand, so the trial has failed."
)

# Warnings that mean the integrator produced garbage; MuJoCo resets the state after them.
_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
_BAD_STATE_WARNING_IDS = np.array([int(w) for w in _BAD_STATE_WARNINGS])


@dataclass(frozen=True)
class ExecutionConfig:
    """Motion, timing and verdict parameters (m, s, rad).

    Segment durations follow from the speeds with a minimum-jerk profile (peak speed 1.875x the
    mean). `control_period_s` is how often the joint targets are updated; physics steps in between.
    """

    control_period_s: float = 0.01
    joint_speed_rad_s: float = 1.0
    approach_speed_m_s: float = 0.08
    lift_speed_m_s: float = 0.20
    min_segment_s: float = 0.3
    # The dwells (after the motion to the pre-grasp and after the approach) and the close run at
    # most this long, and end once everything they wait for is still: every speed below
    # `still_speed` (m/s or rad/s) for `still_s` (the arm's joints for a dwell; the gripper's
    # joints and the object for the close: the fingers have stalled on the object).
    dwell_s: float = 0.2
    close_s: float = 0.8
    still_speed: float = 0.02
    still_s: float = 0.05
    hold_s: float = 1.0
    success_height_m: float = 0.10
    push_tolerance_m: float = 0.02
    # A pad contact counts as squeezing the object (for `missed`) when its normal is this close
    # to the closing axis; a pad edge resting on a face is not a pinch.
    pinch_angle_deg: float = 45.0
    # Largest believable generalised speed (m/s or rad/s): the arm's servos and a dropped object
    # stay far below it; a blow-up exceeds it within a few steps.
    max_dof_speed: float = 100.0
    # Try at most this many grasps of a ranked list (None: all; the paper keeps GPD's top 5).
    max_candidates: int | None = None
    # MuJoCo's sleeping during the execution, when the settled object is at rest (all its speeds
    # below the model's sleep_tolerance): it then costs no collision or solver work until the
    # hand touches it. An object whose resting contacts jitter faster would never fall asleep
    # and only pay for the bookkeeping.
    sleep: bool = True
    # Lift and hold end once the object has touched no robot geom for this long (s): it is
    # falling or back on the table, so the trial has failed and its reason is already known
    # (`pushed`, `missed` or `slipped`); lift_height_m is then the rise at that moment. 0: never.
    release_s: float = 0.1


@dataclass
class ExecutionResult:
    """Outcome of one trial (a ranked list of grasps, the first feasible one executed).

    executed_rank: index in the given list of the executed grasp (None: nothing executed).
    lift_height_m: rise of the object's centre of mass from the start to the end (m).
    displacement_before_close_m: how far the centre of mass moved before the fingers closed (m).
    touches_left_pad / touches_right_pad: object-pad contacts at the end of the hold.
    released_at_s: the simulated time at which lift or hold ended early because the object had
        left the hand (ExecutionConfig.release_s); None when they ran their full length.
    timings_s: wall time (s) of ik (feasibility of all candidates tried), approach (observation
        pose -> pre-grasp -> grasp), close, lift, hold and total.
    frames: RGB images (H, W, 3) uint8 at the phase ends, when asked for.
    """

    success: bool
    reason: FailureReason | None
    executed_rank: int | None
    n_infeasible: int
    infeasible_reasons: list[str]
    lift_height_m: float = 0.0
    displacement_before_close_m: float = 0.0
    touches_left_pad: bool = False
    touches_right_pad: bool = False
    timings_s: dict[str, float] = field(default_factory=dict)
    detail: str = ""
    grasp: Grasp | None = None
    flipped: bool = False
    released_at_s: float | None = None
    frames: list[np.ndarray] | None = None
    frame_labels: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no frames)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("frames", "grasp")}
        d["grasp"] = self.grasp.to_dict() if self.grasp is not None else None
        return d


class _Unstable(Exception):
    """Raised inside the control loop when the physics state is no longer trustworthy."""


class Recorder(Protocol):
    """What watches an execution: `snap` at each phase end (start, pre-grasp, grasp, closed,
    lifted, held), `tick` after every control period. It may only read `data` (the outcome must
    not depend on whether anything watched)."""

    def snap(self, data: mujoco.MjData, label: str) -> None: ...

    def tick(self, data: mujoco.MjData) -> None: ...


class FrameRecorder:
    """RGB snapshots from a fixed free camera looking at `lookat` (world, m); needs an OpenGL
    context (MUJOCO_GL=egl on headless machines). Call `close()` at the end."""

    def __init__(
        self,
        model: mujoco.MjModel,
        lookat: np.ndarray,
        width: int = 400,
        height: int = 300,
        distance_m: float = 0.9,
        azimuth_deg: float = 200.0,
        elevation_deg: float = -15.0,
    ) -> None:
        self._renderer = make_renderer(model, height, width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = lookat
        self.camera.distance = distance_m
        self.camera.azimuth = azimuth_deg
        self.camera.elevation = elevation_deg
        self.frames: list[np.ndarray] = []
        self.labels: list[str] = []

    def snap(self, data: mujoco.MjData, label: str) -> None:
        self._renderer.update_scene(data, camera=self.camera)
        self.frames.append(self._renderer.render().copy())
        self.labels.append(label)

    def tick(self, data: mujoco.MjData) -> None:
        """Phase ends only: nothing between them."""

    def close(self) -> None:
        self._renderer.close()


def _min_jerk(s: float) -> float:
    s = np.float64(min(max(s, 0.0), 1.0))  # numpy scalar arithmetic, as the profile always had
    return float(s**3 * (10.0 - 15.0 * s + 6.0 * s**2))


def _index(ids: np.ndarray) -> slice | np.ndarray:
    """ids as a slice where they are consecutive (indexing by it gives a view, cheaper in the
    per-control-period loop), else the ids themselves."""
    ids = np.asarray(ids)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


def _waypoint_targets(waypoints: np.ndarray, ticks: int) -> np.ndarray:
    """Joint targets (ticks, joints) at the end of each of a segment's control periods: piecewise
    linear along evenly spaced waypoint rows, minimum-jerk timing (progress k / ticks after
    period k). Computed for the whole segment at once: the per-period loop stays cheap."""
    n = len(waypoints) - 1
    u = np.array([_min_jerk(k / ticks) * n for k in range(1, ticks + 1)])
    row = np.minimum(u.astype(np.int64), n - 1)
    return waypoints[row] + (u - row)[:, None] * (waypoints[row + 1] - waypoints[row])


class GraspExecutor:
    """Executes grasps in one Scene (its model and data are stepped in place).

    The grasp contact physics (pad condim, noslip) is part of the robot and scene models.
    """

    def __init__(
        self,
        scene: Scene,
        config: ExecutionConfig | None = None,
        ik_config: IkConfig | None = None,
    ) -> None:
        self.scene = scene
        self.config = config or ExecutionConfig()
        self.ik = GraspIk(scene.model, ik_config)
        model = scene.model
        self._arm_act = _index(arm_actuator_ids(model))
        self._arm_qadr = arm_qpos_adr(model)
        self._arm_dof = _index(arm_dof_adr(model))
        self._gripper_dof = _index(gripper_dof_adr(model))
        self._gripper_act = model.actuator(GRIPPER_ACTUATOR).id
        self._gripper_base = model.body(GRIPPER_PREFIX + "base").id
        self._left = {model.geom(n).id for n in LEFT_PADS}
        self._right = {model.geom(n).id for n in RIGHT_PADS}
        self._object_geoms = set(scene.object_geom_ids.tolist())
        # 1 object, 2 robot, 0 world (the table and floor): a pair sums to 3 only if it is an
        # object-robot contact (MuJoCo never reports a body with itself).
        body = model.geom_bodyid
        part = np.where(body == scene.object_body_id, 1, np.where(body != 0, 2, 0))
        self._object_robot = part[:, None] + part[None, :] == 3  # (ngeom, ngeom)
        self._nstep = max(1, round(self.config.control_period_s / model.opt.timestep))

    # --- state checks --------------------------------------------------------------------------

    def _object_com(self) -> np.ndarray:
        return self.scene.data.xipos[self.scene.object_body_id].copy()

    def pad_contacts(self, max_angle_deg: float | None = None) -> tuple[bool, bool]:
        """(left, right): does the object touch a pad of that finger right now.

        With `max_angle_deg`, only contacts whose normal is within that angle of the gripper's
        closing axis count: the object is squeezed between the pads, not touched by a pad edge.
        """
        data = self.scene.data
        closing = data.xmat[self._gripper_base].reshape(3, 3)[:, 1]
        min_cos = -1.0 if max_angle_deg is None else math.cos(math.radians(max_angle_deg))
        left = right = False
        for c in data.contact[: data.ncon]:
            pair = {int(c.geom1), int(c.geom2)}
            if not pair & self._object_geoms or abs(float(c.frame[:3] @ closing)) < min_cos:
                continue
            left |= bool(pair & self._left)
            right |= bool(pair & self._right)
        return left, right

    def _touches_robot(self) -> bool:
        """Does the object touch any robot geom right now."""
        data = self.scene.data
        if data.ncon == 0:
            return False
        geom = data.contact.geom[: data.ncon]
        return bool(self._object_robot[geom[:, 0], geom[:, 1]].any())

    def _bad_state_warnings(self) -> np.ndarray:
        """How often each of _BAD_STATE_WARNINGS has fired so far (counts)."""
        return self.scene.data.warning.number[_BAD_STATE_WARNING_IDS]

    def _check_stable(self, warnings_before: list[int]) -> None:
        # Runs after every control period, where each numpy call costs several microseconds
        # (the step has just evicted numpy's code from the caches): one test on plain floats
        # that passes only when all is well (a finite sum means finite terms; a NaN or an
        # infinity makes it fail), then the checks in reporting order.
        data = self.scene.data
        qvel = data.qvel.tolist()
        limit = self.config.max_dof_speed
        if (
            math.isfinite(sum(qvel) + sum(data.qpos.tolist()))
            and max(qvel) <= limit
            and min(qvel) >= -limit
            and self._bad_state_warnings().tolist() == warnings_before  # counts only rise
        ):
            return
        counts = self._bad_state_warnings()
        if np.any(counts > warnings_before):
            names = [
                w.name
                for w, n, b in zip(_BAD_STATE_WARNINGS, counts, warnings_before, strict=True)
                if n > b
            ]
            raise _Unstable(f"MuJoCo warning {', '.join(names)} at t = {data.time:.3f} s")
        speed = float(np.abs(data.qvel).max())
        if not (np.isfinite(speed) and np.all(np.isfinite(data.qpos))):
            raise _Unstable(f"non-finite state at t = {data.time:.3f} s")
        if speed > self.config.max_dof_speed:
            raise _Unstable(f"a joint moves at {speed:.0f} (m or rad)/s at t = {data.time:.3f} s")

    # --- motion --------------------------------------------------------------------------------

    def _run(
        self,
        waypoints: np.ndarray | None,
        duration_s: float,
        warnings_before: list[int],
        tick: Callable[[mujoco.MjData], None] | None = None,
        done: Callable[[], bool] | None = None,
        done_s: float = 0.0,
    ) -> bool:
        """Step physics for `duration_s`, moving the arm's targets along `waypoints` (rows of arm
        joints, see _waypoint_targets) if given; tick(data) after each control period (a
        Recorder's). With `done`, stop early once done() has held after every control period
        for done_s; returns whether it did."""
        model, data = self.scene.model, self.scene.data
        period = self._nstep * model.opt.timestep
        ticks = max(1, math.ceil(duration_s / period))
        done_ticks = max(1, math.ceil(done_s / period))
        targets = None if waypoints is None else _waypoint_targets(waypoints, ticks)
        held = 0  # control periods in a row after which done() was true
        for k in range(ticks):
            if targets is not None:
                data.ctrl[self._arm_act] = targets[k]
            mujoco.mj_step(model, data, nstep=self._nstep)
            self._check_stable(warnings_before)
            if tick is not None:
                tick(data)
            if done is not None:
                held = held + 1 if done() else 0
                if held >= done_ticks:
                    return True
        return False

    def _released(self) -> bool:
        """Lift and hold end: the object touches no robot geom."""
        return not self._touches_robot()

    def _still(self, dofs: slice | np.ndarray) -> bool:
        """Every speed of these dofs below still_speed (plain floats: see _check_stable)."""
        qvel = self.scene.data.qvel[dofs].tolist()
        still = self.config.still_speed
        return max(qvel) < still and min(qvel) > -still

    def _arm_still(self) -> bool:
        """A dwell ends: every arm joint slower than still_speed."""
        return self._still(self._arm_dof)

    def _grip_still(self) -> bool:
        """The close ends: the gripper's joints and the object slower than still_speed."""
        return (
            self._still(self._gripper_dof) and self.scene.object_speed() < self.config.still_speed
        )

    def _segment_time(
        self, waypoints: np.ndarray, cartesian_length_m: float, speed: float
    ) -> float:
        """Duration (s) of a waypoint segment from the joint-speed and Cartesian-speed limits."""
        joint = float(np.abs(np.diff(waypoints, axis=0)).sum(axis=0).max())
        mean_speed_time = max(
            joint / self.config.joint_speed_rad_s, cartesian_length_m / speed if speed else 0.0
        )
        return max(self.config.min_segment_s, 1.875 * mean_speed_time)

    # --- trials --------------------------------------------------------------------------------

    def plan_first_feasible(
        self, grasps: Sequence[Grasp]
    ) -> tuple[int | None, GraspPlan | None, list[str], float]:
        """IK-check the grasps in order: (rank, plan) of the first feasible one, the reasons of
        those rejected before it, and the IK wall time (s)."""
        q_now = self.scene.data.qpos[self._arm_qadr].copy()
        reasons: list[str] = []
        t0 = time.perf_counter()
        limit = self.config.max_candidates
        for rank, grasp in enumerate(grasps[:limit] if limit else grasps):
            result = self.ik.plan(grasp, q_now)
            if isinstance(result, Infeasible):
                reasons.append(f"{result.reason}: {result.detail}")
                continue
            return rank, result, reasons, time.perf_counter() - t0
        return None, None, reasons, time.perf_counter() - t0

    def execute(self, grasps: Sequence[Grasp], recorder: Recorder | None = None) -> ExecutionResult:
        """Try-in-order: execute the first feasible grasp of the ranked list (physics in place)."""
        t_start = time.perf_counter()
        rank, plan, reasons, ik_s = self.plan_first_feasible(grasps)
        timings = {"ik": ik_s}
        if plan is None:
            timings["total"] = time.perf_counter() - t_start
            return ExecutionResult(
                success=False,
                reason="infeasible",
                executed_rank=None,
                n_infeasible=len(reasons),
                infeasible_reasons=reasons,
                timings_s=timings,
                detail="no candidate passed the IK check" if grasps else "no grasp candidates",
            )
        result = ExecutionResult(
            success=False,
            reason=None,
            executed_rank=rank,
            n_infeasible=len(reasons),
            infeasible_reasons=reasons,
            timings_s=timings,
            grasp=plan.grasp,
            flipped=plan.flipped,
        )
        model = self.scene.model
        flags = model.opt.enableflags
        if self.config.sleep and self.scene.object_speed() < model.opt.sleep_tolerance:
            model.opt.enableflags = flags | mujoco.mjtEnableBit.mjENBL_SLEEP
        try:
            self._execute_plan(plan, result, recorder)
        except _Unstable as exc:
            result.success, result.reason, result.detail = False, "unstable", str(exc)
        finally:
            model.opt.enableflags = flags  # settling and observing never sleep
        timings["total"] = time.perf_counter() - t_start
        if isinstance(recorder, FrameRecorder):
            result.frames, result.frame_labels = recorder.frames, recorder.labels
        return result

    def _execute_plan(
        self, plan: GraspPlan, result: ExecutionResult, recorder: Recorder | None
    ) -> None:
        cfg, ik_cfg = self.config, self.ik.config
        data = self.scene.data
        snap = (lambda label: recorder.snap(data, label)) if recorder else (lambda label: None)
        tick = recorder.tick if recorder else None
        warnings0 = self._bad_state_warnings().tolist()
        com0 = self._object_com()
        timings = result.timings_s
        snap("start")

        t0 = time.perf_counter()
        to_pre = np.array([data.ctrl[self._arm_act], plan.q_pregrasp])
        self._run(to_pre, self._segment_time(to_pre, 0.0, 0.0), warnings0, tick)
        self._run(None, cfg.dwell_s, warnings0, tick, done=self._arm_still, done_s=cfg.still_s)
        snap("pre-grasp")
        self._run(
            plan.approach_q,
            self._segment_time(plan.approach_q, ik_cfg.pregrasp_distance_m, cfg.approach_speed_m_s),
            warnings0,
            tick,
        )
        self._run(None, cfg.dwell_s, warnings0, tick, done=self._arm_still, done_s=cfg.still_s)
        snap("grasp")
        timings["approach"] = time.perf_counter() - t0
        result.displacement_before_close_m = float(np.linalg.norm(self._object_com() - com0))

        t0 = time.perf_counter()
        data.ctrl[self._gripper_act] = GRIPPER_CTRL_CLOSED
        self._run(None, cfg.close_s, warnings0, tick, done=self._grip_still, done_s=cfg.still_s)
        snap("closed")
        timings["close"] = time.perf_counter() - t0
        closed_left, closed_right = self.pad_contacts(cfg.pinch_angle_deg)

        t0 = time.perf_counter()
        released_check = self._released if cfg.release_s else None
        released = self._run(
            plan.lift_q,
            self._segment_time(plan.lift_q, ik_cfg.lift_height_m, cfg.lift_speed_m_s),
            warnings0,
            tick,
            done=released_check,
            done_s=cfg.release_s,
        )
        snap("lifted")
        timings["lift"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if not released:
            released = self._run(
                None, cfg.hold_s, warnings0, tick, done=released_check, done_s=cfg.release_s
            )
        snap("held")
        timings["hold"] = time.perf_counter() - t0
        result.released_at_s = float(data.time) if released else None

        result.lift_height_m = float(self._object_com()[2] - com0[2])
        result.touches_left_pad, result.touches_right_pad = self.pad_contacts()
        result.success = (
            result.lift_height_m >= cfg.success_height_m
            and result.touches_left_pad
            and result.touches_right_pad
        )
        if result.success:
            return
        if result.displacement_before_close_m > cfg.push_tolerance_m:
            result.reason = "pushed"
            result.detail = (
                f"object moved {result.displacement_before_close_m:.3f} m before closing"
            )
        elif not (closed_left and closed_right):
            result.reason = "missed"
            result.detail = (
                f"after closing, squeezed by the left pad {closed_left}, right pad {closed_right}"
            )
        else:
            result.reason = "slipped"
            result.detail = (
                f"held after closing, then lift height {result.lift_height_m:.3f} m, pad contacts "
                f"left {result.touches_left_pad}, right {result.touches_right_pad}"
            )
