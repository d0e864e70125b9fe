"""Grasp feasibility with mink (the MoveIt! role): IK for pre-grasp, approach line, grasp and lift.

Stage: Grasp -> GraspPlan (joint waypoints) or Infeasible (a reason). The IK runs on its own
robot + table model, so solving never touches the simulated scene.

A grasp is feasible when, from the current arm configuration, every one of these converges to
`IkConfig.position_tol_m` / `orientation_tol_rad` (1 mm / 0.01 rad) within the joint limits while
mink's CollisionAvoidanceLimit keeps every moving robot geom `table_clearance_m` off the table:
the pre-grasp (10 cm back along the approach), then each 1 cm waypoint of the straight approach to
the grasp and of the 15 cm vertical lift; the joint-space move to the pre-grasp is also sampled
against the table. Both gripper turns (the grasp and the grasp turned by pi about its approach)
are planned and the one with the smaller joint move to the pre-grasp wins (that move is known
after the pre-grasp solve, so the loser is not planned further). A failure is `table_collision`
when the same target converges once the table constraint is dropped, else `joint_limit` when a
limited joint ends at its limit, else `unreachable` (found only for the failure a grasp reports).

Frames: the target is the TCP site `gripper/pinch` (robot.TCP_SITE). That site has the same
orientation as the 2F-85 `base` body (identity quat in 2f85.xml), so a site rotation of
`Grasp.T_world_gripper_base()[:3, :3]` puts the gripper base where the Grasp type says.
Only the seven arm joints move; the gripper joints are frozen open.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Literal

import daqp
import mink
import mujoco
import numpy as np

from assets.kinova_gen3.robot import (
    ARM_JOINTS,
    GRIPPER_PREFIX,
    TCP_SITE,
    arm_qpos_adr,
    build_robot_spec,
)
from benchmark.sim.scene import TABLE_GEOM
from grasping.grasp import Grasp

InfeasibleReason = Literal["unreachable", "joint_limit", "table_collision"]

# Rotation by pi about the approach axis (the grasp frame's x): a parallel gripper is symmetric.
_FLIP_ABOUT_APPROACH = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class IkConfig:
    """Tolerances and limits of the feasibility check (m, rad).

    `table_clearance_m` is the smallest robot-table distance an IK solution may have; mink keeps
    it with a CollisionAvoidanceLimit that starts acting `collision_detection_m` before contact.
    """

    position_tol_m: float = 1e-3
    orientation_tol_rad: float = 0.01
    max_iterations: int = 150
    # Iterations per approach/lift waypoint: each one starts from the previous solution 1 cm away.
    waypoint_iterations: int = 30
    damping: float = 1e-4
    posture_cost: float = 1e-3
    table_clearance_m: float = 0.002
    collision_detection_m: float = 0.03
    joint_limit_margin_rad: float = 1e-3
    # Largest joint change per IK iteration (rad): the table constraint is linearised, so long
    # steps could tunnel into the table.
    max_step_rad: float = 0.3
    pregrasp_distance_m: float = 0.10
    lift_height_m: float = 0.15
    waypoint_spacing_m: float = 0.01
    # Configurations checked against the table on the joint-space move to the pre-grasp.
    transfer_samples: int = 10
    try_flipped: bool = True


@dataclass(frozen=True)
class IkSolution:
    """One IK solve: arm joints (rad, joint_1..7) and how close the TCP got to its target."""

    q_arm: np.ndarray
    converged: bool
    position_error_m: float
    orientation_error_rad: float
    table_distance_m: float
    at_joint_limit: bool
    iterations: int


@dataclass(frozen=True)
class GraspPlan:
    """A feasible grasp as joint waypoints (rad, rows joint_1..7).

    `grasp` is the grasp actually planned (possibly turned by pi about its approach axis).
    `approach_q[0]` is the pre-grasp, `approach_q[-1]` the grasp; `lift_q[0]` is the grasp and
    `lift_q[-1]` the grasp raised by the lift height. Waypoints are `waypoint_spacing_m` apart.
    """

    grasp: Grasp
    flipped: bool
    approach_q: np.ndarray
    lift_q: np.ndarray
    ik_time_s: float

    @property
    def q_pregrasp(self) -> np.ndarray:
        return self.approach_q[0]


@dataclass(frozen=True)
class Infeasible:
    """Why a grasp was rejected: the reason of the most promising orientation, and a detail."""

    reason: InfeasibleReason
    detail: str
    ik_time_s: float = 0.0


@dataclass(frozen=True)
class _Failure:
    """A rejected stage. A failed solve's reason needs one more, table-free solve of `target` from
    `q_start`; it is run only for the failure a grasp reports (`reason` None until then)."""

    detail: str
    reason: InfeasibleReason | None = None
    target: mink.SE3 | None = None
    q_start: np.ndarray | None = None
    iterations: int = 0


@dataclass(frozen=True)
class _Attempt:
    """One gripper turn of a grasp: its plan, or how far planning got and why it stopped.

    `pregrasp` is the solved pre-grasp (rad) once stage 0 passed; `joint_travel` the largest joint
    move (rad) to it."""

    grasp: Grasp
    flipped: bool
    plan: GraspPlan | None = None
    failure: _Failure | None = None
    stage_reached: int = 0
    joint_travel: float = 0.0
    pregrasp: np.ndarray | None = None


def _robot_geoms(model: mujoco.MjModel) -> list[int]:
    """Collision geoms of the moving arm and gripper: base_link is welded to the world and rests
    on the table, so geoms of bodies welded to the world are left out."""
    return [
        g
        for g in range(model.ngeom)
        if model.body_weldid[model.geom_bodyid[g]] != 0
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def build_ik_model(scene_model: mujoco.MjModel) -> mujoco.MjModel:
    """The robot with a copy of the scene's table box (same pose, size), nothing else."""
    table = scene_model.geom(TABLE_GEOM)
    spec = build_robot_spec()
    spec.worldbody.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=table.size.copy(),
        pos=table.pos.copy(),
        quat=table.quat.copy(),
    )
    return spec.compile()


def grasp_tcp_target(grasp: Grasp, offset_world: np.ndarray | None = None) -> mink.SE3:
    """TCP site pose for a grasp: base-body rotation, pinch position (+ a world offset, m)."""
    position = grasp.position_world if offset_world is None else grasp.position_world + offset_world
    rotation = grasp.T_world_gripper_base()[:3, :3]
    return mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position)


def flipped(grasp: Grasp) -> Grasp:
    """The same grasp turned by pi about its approach axis (closing and finger axis negated)."""
    return Grasp(
        position_world=grasp.position_world,
        rotation_world=grasp.rotation_world @ _FLIP_ABOUT_APPROACH,
        width_m=grasp.width_m,
        score=grasp.score,
        rank=grasp.rank,
        source=grasp.source,
    )


class _TableLimit(mink.CollisionAvoidanceLimit):
    """mink's CollisionAvoidanceLimit between the robot geoms and the table box, with a tighter
    broadphase: a geom whose bounding sphere is farther than the detection distance (plus 1 mm)
    from the box itself, not from the box's bounding sphere, is skipped. mj_geomDistance returns
    `distmax` for such a pair and mink drops it, so the rows are the same, at a fraction of the
    narrow-phase queries (the table's bounding sphere reaches over the whole workspace)."""

    _SLACK_M = 1e-3

    def __init__(self, model: mujoco.MjModel, robot_geoms: list[int], table: int, **kwargs) -> None:
        super().__init__(model, geom_pairs=[(robot_geoms, [table])], **kwargs)
        pairs = np.array(self.geom_id_pairs, dtype=int).reshape(-1, 2)
        self._other = np.where(pairs[:, 0] == table, pairs[:, 1], pairs[:, 0])
        self._table = table
        self._reach = model.geom_rbound[self._other] + (
            self.collision_detection_distance + self._SLACK_M
        )

    def _broadphase_survivors(self, data: mujoco.MjData) -> np.ndarray:
        survivors = super()._broadphase_survivors(data)
        rotation = data.geom_xmat[self._table].reshape(3, 3)
        local = (data.geom_xpos[self._other[survivors]] - data.geom_xpos[self._table]) @ rotation
        outside = np.maximum(np.abs(local) - self.model.geom_size[self._table], 0.0)
        return survivors[np.einsum("ij,ij->i", outside, outside) <= self._reach[survivors] ** 2]


def _rows(constraint: mink.Constraint) -> tuple[np.ndarray, np.ndarray]:
    """A limit's (G, h); mink returns None for both only for a limit with no rows, which none of
    this IK's limits is."""
    if constraint.G is None or constraint.h is None:
        raise ValueError("an IK limit has no rows")
    return constraint.G, constraint.h


class _DiffIkStep:
    """One step of `mink.solve_ik(configuration, [frame, posture], 1.0, "daqp", damping,
    limits=[joint, velocity(, table)], constraints=[freeze])`, bit for bit.

    The tasks' errors, Jacobians and weights and the limits' rows come from mink's own methods and
    the QP goes to DAQP exactly as qpsolvers hands it over; what is saved is the per-call
    assembly: the posture Jacobian, the velocity-limit rows (dt = 1), the joint-limit matrix and
    the gripper-freezing equality are constant and built once, and mink's configuration check
    (it only logs a warning) is left out. tests/test_execution_speed.py checks the step against
    mink.solve_ik.
    """

    def __init__(
        self,
        configuration: mink.Configuration,
        frame: mink.FrameTask,
        posture: mink.PostureTask,
        joint_limit: mink.ConfigurationLimit,
        velocity_limit: mink.VelocityLimit,
        freeze: mink.DofFreezingTask,
        damping: float,
    ) -> None:
        self.configuration, self.frame, self.posture = configuration, frame, posture
        self.joint_limit, self.damping = joint_limit, damping
        self._posture_jacobian = posture.compute_jacobian(configuration)
        # The joint-limit rows are [I; -I] on the limited dofs (hinges and slides only; a ball
        # joint's row would move with q); only their bounds depend on q.
        self._joint_G, _ = _rows(joint_limit.compute_qp_inequalities(configuration, 1.0))
        if self._joint_G.shape[0] != 2 * len(joint_limit.indices):
            raise ValueError("the IK model has a limited ball joint: the arm has hinges only")
        self._velocity_G, self._velocity_h = _rows(
            velocity_limit.compute_qp_inequalities(configuration, 1.0)
        )
        self._freeze_A = freeze.compute_jacobian(configuration)
        self._freeze_b = -freeze.gain * freeze.compute_error(configuration)
        self._dq = np.empty((2, configuration.model.nv))

    def _joint_h(self) -> np.ndarray:
        """The bounds of mink's ConfigurationLimit rows at the current q, computed as it does."""
        limit, model, q = self.joint_limit, self.configuration.model, self.configuration.q
        to_upper, from_lower = self._dq
        mujoco.mj_differentiatePos(model, to_upper, 1.0, q, limit.upper)
        mujoco.mj_differentiatePos(model, from_lower, 1.0, limit.lower, q)
        return np.concatenate(
            [limit.gain * to_upper[limit.indices], limit.gain * from_lower[limit.indices]]
        )

    def velocity(
        self,
        frame_error: np.ndarray,
        frame_jacobian: np.ndarray,
        table: mink.CollisionAvoidanceLimit | None,
    ) -> np.ndarray | None:
        """The joint velocity (rad/s, tangent space) at the configuration's current q, given the
        frame task's error and Jacobian there; None when DAQP finds no solution."""
        conf = self.configuration
        nv = conf.model.nv
        w_frame, e_frame, mu_frame = self.frame._weighted_residual(frame_error, frame_jacobian)
        w_post, e_post, mu_post = self.posture._weighted_residual(
            self.posture.compute_error(conf), self._posture_jacobian
        )
        weights = np.vstack([w_frame, w_post])
        H = weights.T @ weights
        c = -(np.concatenate([e_frame, e_post]) @ weights)
        mu_total = 0.0
        mu_total += mu_frame
        mu_total += mu_post
        H.flat[:: nv + 1] += self.damping + mu_total
        G_rows = [self._joint_G, self._velocity_G]
        h_rows = [self._joint_h(), self._velocity_h]
        if table is not None:
            near_G, near_h = _rows(table.compute_qp_inequalities(conf, 1.0))
            G_rows.append(near_G)
            h_rows.append(near_h)
        G_rows.append(self._freeze_A)
        h_rows.append(self._freeze_b)
        n_ineq = sum(len(h) for h in h_rows[:-1])
        upper = np.concatenate(h_rows)
        sense = np.zeros(len(upper), dtype=np.intc)
        sense[n_ineq:] = 5  # DAQP's code for an equality row
        x, _, exitflag, _ = daqp.solve(
            H, c, np.vstack(G_rows), upper, np.full(len(upper), -1e30), sense, primal_start=None
        )
        return x if exitflag > 0 else None


class GraspIk:
    """Feasibility checker for one scene layout (the table pose comes from the scene model)."""

    def __init__(self, scene_model: mujoco.MjModel, config: IkConfig | None = None) -> None:
        self.config = config or IkConfig()
        self.model = build_ik_model(scene_model)
        self.configuration = mink.Configuration(self.model)
        self._arm_qadr = arm_qpos_adr(self.model)
        self._table = self.model.geom(TABLE_GEOM).id
        self._robot_geoms = _robot_geoms(self.model)
        gripper_dofs = [
            self.model.jnt_dofadr[j]
            for j in range(self.model.njnt)
            if self.model.joint(j).name.startswith(GRIPPER_PREFIX)
        ]
        cfg = self.config
        self._task = mink.FrameTask(TCP_SITE, "site", position_cost=1.0, orientation_cost=1.0)
        self._posture = mink.PostureTask(self.model, cost=cfg.posture_cost)
        freeze = mink.DofFreezingTask(self.model, dof_indices=gripper_dofs)
        self._step = _DiffIkStep(
            self.configuration,
            self._task,
            self._posture,
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, {name: cfg.max_step_rad for name in ARM_JOINTS}),
            freeze,
            cfg.damping,
        )
        self._table_limit = _TableLimit(
            self.model,
            self._robot_geoms,
            self._table,
            minimum_distance_from_collisions=cfg.table_clearance_m,
            collision_detection_distance=cfg.collision_detection_m,
        )
        limited = [
            (i, self.model.jnt_range[self.model.joint(name).id])
            for i, name in enumerate(ARM_JOINTS)
            if self.model.jnt_limited[self.model.joint(name).id]
        ]
        self._limited_idx = np.array([i for i, _ in limited])
        self._limited_range = np.array([r for _, r in limited])

    # --- single solves -------------------------------------------------------------------------

    def table_distance(self, q_arm: np.ndarray) -> float:
        """Smallest distance (m) between any robot collision geom and the table at `q_arm`."""
        self._set_arm(q_arm)
        return self._table_distance_current()

    def _table_distance_current(self) -> float:
        distmax = 0.1
        data = self.configuration.data
        fromto = np.empty(6)
        return min(
            mujoco.mj_geomDistance(self.model, data, g, self._table, distmax, fromto)
            for g in self._robot_geoms
        )

    def _set_arm(self, q_arm: np.ndarray) -> None:
        q = self.model.qpos0.copy()
        q[self._arm_qadr] = q_arm
        self.configuration.update(q)

    def solve(
        self,
        target: mink.SE3,
        q_start: np.ndarray,
        max_iterations: int,
        avoid_table: bool = True,
    ) -> IkSolution:
        """Iterate mink IK from `q_start` (rad) toward the TCP `target` (world).

        With `avoid_table` False the table constraint is dropped (used to tell a grasp that the
        table blocks from one that is out of reach anyway).
        """
        cfg = self.config
        table = self._table_limit if avoid_table else None
        self._set_arm(q_start)
        self._task.set_target(target)
        self._posture.set_target(self.configuration.q)
        iterations = 0
        for iterations in range(1, max_iterations + 1):  # noqa: B007 - read after the loop
            error, jacobian = self._task._error_and_jacobian(self.configuration)
            pos_err, rot_err = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
            if pos_err < cfg.position_tol_m and rot_err < cfg.orientation_tol_rad:
                break
            velocity = self._step.velocity(error, jacobian, table)
            if velocity is None:
                break
            self.configuration.integrate_inplace(velocity, 1.0)
        error = self._task.compute_error(self.configuration)
        pos_err, rot_err = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
        q_arm = self.configuration.q[self._arm_qadr].copy()
        return IkSolution(
            q_arm=q_arm,
            converged=pos_err < cfg.position_tol_m and rot_err < cfg.orientation_tol_rad,
            position_error_m=pos_err,
            orientation_error_rad=rot_err,
            table_distance_m=self._table_distance_current(),
            at_joint_limit=self._at_joint_limit(q_arm),
            iterations=iterations,
        )

    def _at_joint_limit(self, q_arm: np.ndarray) -> bool:
        if len(self._limited_idx) == 0:
            return False
        q = q_arm[self._limited_idx]
        margin = self.config.joint_limit_margin_rad
        lo, hi = self._limited_range[:, 0], self._limited_range[:, 1]
        return bool(np.any((q < lo + margin) | (q > hi - margin)))

    def _failure_reason(
        self, target: mink.SE3, q_start: np.ndarray, iterations: int
    ) -> InfeasibleReason:
        """Why `target` failed: solved again without the table, a pose that converges (and only
        then hits the table) is a table collision; otherwise a limit joint or plain reach."""
        free = self.solve(target, q_start, iterations, avoid_table=False)
        if free.converged:
            return "table_collision"
        return "joint_limit" if free.at_joint_limit else "unreachable"

    # --- whole grasps --------------------------------------------------------------------------

    def _segment(
        self, stage: str, grasp: Grasp, offsets: np.ndarray, q_first: np.ndarray, iterations: int
    ) -> tuple[np.ndarray, _Failure | None]:
        """Solve the TCP targets `grasp + offsets[k]` (world, m) in turn, each from the last.

        Returns [q_first, solutions...] up to the first failure, and that failure (or None).
        """
        clearance = self.config.table_clearance_m
        qs = [np.asarray(q_first, dtype=float)]
        for k, offset in enumerate(offsets):
            target = grasp_tcp_target(grasp, offset)
            sol = self.solve(target, qs[-1], iterations)
            if not sol.converged or sol.table_distance_m < clearance:
                where = f"waypoint {k + 1}/{len(offsets)}" if len(offsets) > 1 else "target"
                return np.array(qs), _Failure(
                    f"{stage} {where}: position error {sol.position_error_m:.3f} m, orientation "
                    f"error {sol.orientation_error_rad:.3f} rad, table distance "
                    f"{sol.table_distance_m:.3f} m",
                    target=target,
                    q_start=qs[-1],
                    iterations=iterations,
                )
            qs.append(sol.q_arm)
        return np.array(qs), None

    def _infeasible(self, failure: _Failure, elapsed_s: float) -> Infeasible:
        reason = failure.reason
        if reason is None:
            assert failure.target is not None and failure.q_start is not None
            reason = self._failure_reason(failure.target, failure.q_start, failure.iterations)
        return Infeasible(reason, failure.detail, elapsed_s)

    def _line_offsets(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """TCP offsets (m) every `waypoint_spacing_m` along start -> end, start excluded."""
        n = max(1, int(np.ceil(np.linalg.norm(end - start) / self.config.waypoint_spacing_m)))
        return start + np.outer(np.arange(1, n + 1) / n, end - start)

    def _start_attempt(self, grasp: Grasp, q_start: np.ndarray, is_flipped: bool) -> _Attempt:
        """Stage 0 of a gripper turn: the pre-grasp, 10 cm back along the approach."""
        back = -self.config.pregrasp_distance_m * grasp.approach
        pre, failure = self._segment(
            "pre-grasp", grasp, back[None], q_start, self.config.max_iterations
        )
        if failure is not None:
            return _Attempt(grasp, is_flipped, failure=failure, stage_reached=0)
        travel = float(np.abs(pre[-1] - q_start).max())
        return _Attempt(grasp, is_flipped, stage_reached=1, joint_travel=travel, pregrasp=pre[-1])

    def _finish_attempt(self, attempt: _Attempt, q_start: np.ndarray) -> _Attempt:
        """The stages after the pre-grasp: the joint-space transfer, the approach, the lift."""
        cfg, grasp, pre = self.config, attempt.grasp, attempt.pregrasp
        assert pre is not None
        back = -cfg.pregrasp_distance_m * grasp.approach
        up = np.array([0.0, 0.0, cfg.lift_height_m])
        turn = functools.partial(_Attempt, grasp, attempt.flipped)
        # The move to the pre-grasp is a straight line in joint space: sample it against the table.
        for u in np.linspace(0.0, 1.0, cfg.transfer_samples + 2)[1:-1]:
            distance = self.table_distance(q_start + u * (pre - q_start))
            if distance < cfg.table_clearance_m:
                detail = (
                    f"joint-space move to the pre-grasp passes {distance:.3f} m from the "
                    f"table at {u:.0%} of the way"
                )
                return turn(failure=_Failure(detail, "table_collision"), stage_reached=1)
        approach_q, failure = self._segment(
            "approach", grasp, self._line_offsets(back, np.zeros(3)), pre, cfg.waypoint_iterations
        )
        if failure is not None:
            return turn(failure=failure, stage_reached=1)
        lift_q, failure = self._segment(
            "lift",
            grasp,
            self._line_offsets(np.zeros(3), up),
            approach_q[-1],
            cfg.waypoint_iterations,
        )
        if failure is not None:
            return turn(failure=failure, stage_reached=2)
        plan = GraspPlan(grasp, attempt.flipped, approach_q, lift_q, ik_time_s=0.0)
        return turn(plan=plan, stage_reached=3, joint_travel=attempt.joint_travel)

    def plan(self, grasp: Grasp, q_start: np.ndarray) -> GraspPlan | Infeasible:
        """Plan `grasp` from the arm configuration `q_start` (rad), trying both gripper turns.

        When both are feasible the one needing the smaller largest joint move to the pre-grasp
        wins (the grasp as given on a tie); when neither is, the reason comes from the one that
        got further (again the grasp as given on a tie).
        """
        t0 = time.perf_counter()
        q_start = np.asarray(q_start, float)
        turns = [(grasp, False)]
        if self.config.try_flipped:
            turns.append((flipped(grasp), True))
        attempts = [self._start_attempt(g, q_start, f) for g, f in turns]
        # The travel to the pre-grasp is known after stage 0, so the turns are finished in the
        # order of that rule: the first feasible one wins and the other need not be planned.
        started = [i for i, a in enumerate(attempts) if a.failure is None]
        for i in sorted(started, key=lambda i: attempts[i].joint_travel):
            attempts[i] = self._finish_attempt(attempts[i], q_start)
            best = attempts[i].plan
            if best is not None:
                elapsed = time.perf_counter() - t0
                return GraspPlan(best.grasp, best.flipped, best.approach_q, best.lift_q, elapsed)
        furthest = max(attempts, key=lambda a: a.stage_reached)
        assert furthest.failure is not None
        return self._infeasible(furthest.failure, time.perf_counter() - t0)
