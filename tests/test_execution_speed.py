"""The faster IK paths give exactly what the plain ones give: mink.solve_ik, both turns planned."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from assets.kinova_gen3.robot import ARM_JOINTS, GRIPPER_PREFIX, OBSERVATION_QPOS
from benchmark.execution.ik import GraspIk, GraspPlan, flipped, grasp_tcp_target
from benchmark.sim.scene import Scene
from grasping.grasp import Grasp

TOP_DOWN = np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@pytest.fixture(scope="module")
def ik(tmp_path_factory: pytest.TempPathFactory) -> GraspIk:
    mjcf = tmp_path_factory.mktemp("box") / "box.xml"
    mjcf.write_text(
        "<mujoco><worldbody><body name='object'><freejoint/>"
        "<geom type='box' size='0.025 0.04 0.06' pos='0 0 0.06' mass='0.2'/>"
        "</body></worldbody></mujoco>"
    )
    return GraspIk(Scene(mjcf).model)


def _mink_problem(ik: GraspIk, avoid_table: bool) -> tuple[list, list, list]:
    """The tasks, limits and constraints GraspIk.solve stands for, built as mink documents."""
    model, cfg = ik.model, ik.config
    gripper_dofs = [
        model.jnt_dofadr[j]
        for j in range(model.njnt)
        if model.joint(j).name.startswith(GRIPPER_PREFIX)
    ]
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, {name: cfg.max_step_rad for name in ARM_JOINTS}),
    ]
    if avoid_table:
        limits.append(
            mink.CollisionAvoidanceLimit(
                model,
                geom_pairs=[(ik._robot_geoms, [ik._table])],
                minimum_distance_from_collisions=cfg.table_clearance_m,
                collision_detection_distance=cfg.collision_detection_m,
            )
        )
    freeze = [mink.DofFreezingTask(model, dof_indices=gripper_dofs)]
    return [ik._task, ik._posture], limits, freeze


@pytest.mark.parametrize(
    ("position", "avoid_table"),
    [
        ((0.55, 0.0, 0.09), True),  # reachable
        ((0.45, 0.2, -0.02), True),  # below the table top: the table rows bind
        ((0.45, 0.2, -0.02), False),
        ((1.5, 0.0, 0.1), True),  # out of reach: steps at the velocity limit
    ],
)
def test_ik_step_is_mink_solve_ik_bit_for_bit(
    ik: GraspIk, position: tuple[float, float, float], avoid_table: bool
) -> None:
    tasks, limits, constraints = _mink_problem(ik, avoid_table)
    grasp = Grasp(np.array(position), TOP_DOWN, width_m=0.05, score=1.0)
    conf = ik.configuration
    ik._set_arm(np.array(OBSERVATION_QPOS))
    ik._task.set_target(grasp_tcp_target(grasp))
    ik._posture.set_target(conf.q)
    table_rows_bound = pruned = False
    for _ in range(40):
        expected = mink.solve_ik(
            conf, tasks, 1.0, "daqp", ik.config.damping, limits=limits, constraints=constraints
        )
        error, jacobian = ik._task._error_and_jacobian(conf)
        velocity = ik._step.velocity(error, jacobian, ik._table_limit if avoid_table else None)
        assert velocity is not None
        np.testing.assert_array_equal(velocity, expected)
        rows = ik._table_limit.compute_qp_inequalities(conf, 1.0)
        table_rows_bound |= bool(np.any(np.isfinite(rows.h)))
        plain = super(type(ik._table_limit), ik._table_limit)._broadphase_survivors(conf.data)
        pruned |= len(ik._table_limit._broadphase_survivors(conf.data)) < len(plain)
        conf.integrate_inplace(velocity, 1.0)
    assert pruned  # the tighter table broadphase skipped pairs mink's would query
    if position[2] < 0.0 and avoid_table:
        assert table_rows_bound


def _plan_both_turns(ik: GraspIk, grasp: Grasp, q_start: np.ndarray) -> GraspPlan | None:
    """Both turns planned to the end, the smaller joint move to the pre-grasp winning."""
    plans = []
    for g, is_flipped in ((grasp, False), (flipped(grasp), True)):
        attempt = ik._start_attempt(g, q_start, is_flipped)
        if attempt.failure is None:
            attempt = ik._finish_attempt(attempt, q_start)
        if attempt.plan is not None:
            plans.append((attempt.joint_travel, attempt.plan))
    return min(plans, key=lambda p: p[0])[1] if plans else None


@pytest.mark.parametrize("yaw_deg", [0.0, 60.0, 120.0])
def test_plan_finishes_only_the_turn_that_wins(ik: GraspIk, yaw_deg: float) -> None:
    yaw = np.radians(yaw_deg)
    turn = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0, 0, 1]])
    grasp = Grasp(np.array([0.55, 0.05, 0.09]), turn @ TOP_DOWN, width_m=0.05, score=1.0)
    q_start = np.array(OBSERVATION_QPOS, dtype=float)
    expected = _plan_both_turns(ik, grasp, q_start)
    plan = ik.plan(grasp, q_start)
    assert isinstance(plan, GraspPlan) and expected is not None
    assert plan.flipped == expected.flipped
    np.testing.assert_array_equal(plan.approach_q, expected.approach_q)
    np.testing.assert_array_equal(plan.lift_q, expected.lift_q)
