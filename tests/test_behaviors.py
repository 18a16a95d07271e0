"""Behaviors of thesis §3.2.3 on constructed inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.behaviors.base import Stimulus
from controllers.behaviors.environment_monitor import EnvironmentMonitor
from controllers.behaviors.heuristic_wander import heuristic_wander, quantised_angle, rotate_about
from controllers.behaviors.obstacle_avoidance import (
    ObstacleAvoidance,
    boundary_points,
    boundary_tangents,
    obstacle_groups,
)
from controllers.behaviors.physical_situation import (
    LOCAL_MINIMUM,
    NOT_STUCK,
    PHYSICAL_STUCK,
    SituationRow,
    SwarmSituation,
)
from controllers.behaviors.robot_separation import RobotSeparation
from controllers.behaviors.state_evaluation import (
    ADAPTIVE,
    COMMUNICATION,
    HEURISTIC,
    TARGET,
    bus_lines,
    unit_mask,
)
from controllers.behaviors.target_reaching import TargetReaching, nearest_target
from controllers.fields import force_magnitude, table1
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import BannedRegion
from mjswarm.types import Perception, RobotDetections, TargetDetection, TaskKind

T1 = table1(psr=10.0, odsr=10.0, rsdsr=5.0, cr=50.0)
UP = np.array([0.0, 0.0, 1.0])


def perception(pos=(0.0, 0.0), heading_deg=0.0, t=0.0, **kw) -> Perception:
    h = math.radians(heading_deg)
    defaults = dict(
        robot_id=0,
        time=t,
        position=np.array([pos[0], pos[1], 0.0]),
        yaw=h,
        heading=np.array([math.cos(h), math.sin(h), 0.0]),
        velocity=np.zeros(3),
        terrain_normal=UP,
        primary_type=0,
        has_comm_unit=True,
    )
    return Perception(**(defaults | kw))


def target(tid, xy, sensor_type=0, ready=True) -> TargetDetection:
    p = np.array([xy[0], xy[1], 0.0])
    return TargetDetection(
        tid, tid, TaskKind.UNCORRELATED, sensor_type, 1, 10.0, 0, ready, p, float(np.linalg.norm(p))
    )


def wall(x, y0, y1, step=0.25) -> np.ndarray:
    y = np.arange(y0, y1 + 1e-9, step)
    return np.stack([np.full_like(y, x), y, np.zeros_like(y)], axis=1)


# --- target reaching (§3.2.3.1) -------------------------------------------------------------


def test_nearest_detected_target_it_can_serve_is_chosen():
    ts = (
        target(1, (6.0, 0.0)),
        target(2, (3.0, 0.0), sensor_type=1),
        target(3, (4.0, 0.0), ready=False),
        target(4, (5.0, 1.0)),
    )
    assert nearest_target(np.zeros(3), ts, primary_type=0).task_id == 4
    assert nearest_target(np.zeros(3), ts, primary_type=None).task_id == 2
    assert nearest_target(np.zeros(3), (), 0) is None


def test_target_reaching_attracts_with_eq1_magnitude_up_to_the_sensor_range():
    tr = TargetReaching(T1["target_reaching"])
    out = tr.respond(Stimulus(perception(), target_goal=np.array([0.0, 5.0, 0.0])))
    assert out.triggered
    np.testing.assert_allclose(out.force, [0.0, force_magnitude(5.0, T1["target_reaching"]), 0.0])
    # a target detected beyond x3 = PSR − 2 (here 9 m of PSR 10 m) still pulls, with F2 (§6.3)
    far = tr.respond(Stimulus(perception(), target_goal=np.array([9.0, 0.0, 0.0])))
    assert far.triggered
    np.testing.assert_allclose(far.force, [20.0, 0.0, 0.0])
    assert not tr.respond(Stimulus(perception())).triggered


# --- robot separation (§3.2.3.3) ------------------------------------------------------------


def test_robot_separation_repels_from_robots_inside_rsdsr_only():
    rs = RobotSeparation(T1["robot_separation"], rsdsr=5.0)
    robots = RobotDetections.of((1, [2.5, 0.0, 0.0], 2.5), (2, [0.0, 7.0, 0.0], 7.0))
    out = rs.respond(Stimulus(perception(robots=robots)))
    assert out.triggered and out.info["count"] == 1
    np.testing.assert_allclose(out.force, [-11.0, 0.0, 0.0])  # F2 = 11 at x2 = RSDSR − 2.5


# --- environment monitor (§3.2.2.7, §3.2.3.7) -----------------------------------------------


def test_environment_monitor_repels_from_slope_over_limit_points():
    em = EnvironmentMonitor(T1["environment_monitor"])
    steep = np.array([[0.0, 3.0, 0.0]])
    out = em.respond(Stimulus(perception(steep_points=steep)))
    assert out.triggered
    assert out.force[1] == pytest.approx(-force_magnitude(3.0, T1["environment_monitor"]))


def test_banned_region_repels_only_inside_its_time_window():
    region = BannedRegion(rect=(2.0, -5.0, 10.0, 5.0), start=100.0, stop=200.0)
    em = EnvironmentMonitor(T1["environment_monitor"], (region,))
    before = em.respond(Stimulus(perception(t=50.0)))
    during = em.respond(Stimulus(perception(t=150.0)))
    after = em.respond(Stimulus(perception(t=200.0)))
    assert not before.triggered and not after.triggered
    assert during.triggered
    np.testing.assert_allclose(during.force, [-40.0, 0.0, 0.0])  # 2 m away: F1 region boundary


def test_robot_inside_a_banned_region_is_pushed_out_through_the_nearest_edge():
    region = BannedRegion(rect=(-1.0, -10.0, 10.0, 10.0), start=0.0)
    out = EnvironmentMonitor(T1["environment_monitor"], (region,)).respond(
        Stimulus(perception(t=1.0))
    )
    np.testing.assert_allclose(out.force, [-40.0, 0.0, 0.0])


@pytest.mark.parametrize("banned", [(), (BannedRegion(rect=(-1.0, -1.0, 1.0, 1.0)),)])
def test_environment_monitor_answers_each_robot_of_a_swarm_as_alone(banned):
    em = EnvironmentMonitor(T1["environment_monitor"], banned)
    rng = np.random.default_rng(7)
    robots = [
        perception(
            pos=tuple(rng.uniform(-5.0, 5.0, 2)),
            t=3.0,
            steep_points=rng.uniform(-6.0, 6.0, (int(rng.integers(0, 4)) * (i % 2), 3)),
        )
        for i in range(12)
    ]
    robots[0] = perception(pos=(0.2, 0.0), t=3.0)  # inside the region when banned
    batch = Perceptions.of(robots)
    at = np.array([5, 0, 11, 2, 7, 1])
    answers = em.respond_all(batch, at)
    for j, i in enumerate(at.tolist()):
        alone = em.respond(Stimulus(robots[i]))
        got = answers[j]
        assert np.array_equal(got.force, alone.force) and got.triggered == alone.triggered
        assert got.info == alone.info
        assert bool(got.info) == bool(banned or len(robots[i].steep_points))  # else nothing


# --- obstacle avoidance (§3.2.3.2) ----------------------------------------------------------


def test_tangential_force_turns_along_a_wall_ahead():
    # wall x = 1.2 m ahead; robot heading 30° left of the wall normal
    oa = ObstacleAvoidance(T1["obstacle_repulsive"], T1["obstacle_tangential"], n_points=7, gap=1.0)
    pts = wall(1.2, -4.0, 4.0)
    for heading, side in ((30.0, 1.0), (-30.0, -1.0)):
        out = oa.respond(Stimulus(perception(heading_deg=heading, obstacle_points=pts)))
        assert out.triggered
        # one straight wall, symmetric about the robot: it pushes straight back with eq. (1)
        # at its nearest point
        repulsive = [-force_magnitude(1.2, T1["obstacle_repulsive"]), 0.0, 0.0]
        tangential = out.force - repulsive
        # along the wall (y) in the heading's sense, magnitude |F_tan|·sin(30°)
        mag = force_magnitude(1.2, T1["obstacle_tangential"])
        np.testing.assert_allclose(tangential, [0.0, side * mag * 0.5, 0.0], atol=1e-9)
        assert out.info["tangential"] == pytest.approx(mag * 0.5)


def test_total_avoidance_force_steers_a_robot_heading_into_a_wall_sideways():
    oa = ObstacleAvoidance(T1["obstacle_repulsive"], T1["obstacle_tangential"])
    out = oa.respond(Stimulus(perception(heading_deg=20.0, obstacle_points=wall(1.5, -4.0, 4.0))))
    assert out.force[0] < 0 and out.force[1] > 0  # away from the wall and along it to the left


def test_boundary_curve_tangent_follows_a_curved_obstacle():
    # circle of radius 3 centred at (4, 0): nearest point (1, 0) has a vertical tangent,
    # the point at 30° around has tangent perpendicular to its radius
    ang = np.radians(np.arange(120, 241, 5))
    pts = np.stack([4 + 3 * np.cos(ang), 3 * np.sin(ang)], axis=1)
    idx = boundary_points([pts], [int(np.argmin(np.linalg.norm(pts, axis=1)))], 7, 1.0)[0]
    t = boundary_tangents([pts[idx]], np.zeros((1, 2)))[0]
    assert abs(t[0]) < 1e-6 and abs(abs(t[1]) - 1) < 1e-6
    robot = np.array([4 + 5 * np.cos(np.radians(150)), 5 * np.sin(np.radians(150))])
    k = int(np.argmin(np.linalg.norm(pts - robot, axis=1)))
    t2 = boundary_tangents([pts[boundary_points([pts], [k], 7, 1.0)[0]]], robot[None])[0]
    radius = pts[k] - np.array([4.0, 0.0])
    assert abs(np.dot(t2, radius / np.linalg.norm(radius))) < 0.02


def test_boundary_tangent_is_the_slope_of_the_least_squares_cubic():
    # §3.2.3.2 steps 3-4: in the frame with its ordinate from the nearest point to the
    # robot, the tangent's slope is that of the least-squares polynomial (degree ≤ 3) at the
    # nearest point; np.linalg.lstsq is the oracle
    rng = np.random.default_rng(3)
    for _ in range(300):
        k = int(rng.integers(2, 8))
        s = np.sort(rng.uniform(-2.0, 2.0, k))
        s[0] = 0.0  # the nearest point first, at the frame's origin
        b = 0.4 * s * s - 0.2 * s**3 + 0.3 * s + rng.normal(0.0, 0.05, k)
        b[0] = 0.0
        robot = np.array([0.0, rng.uniform(0.5, 4.0)])  # on the ordinate
        pts = np.column_stack([s, b])
        c, angle = rng.uniform(-50.0, 50.0, 2), rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        t = boundary_tangents([pts @ rot.T + c], (robot @ rot.T + c)[None])[0] @ rot
        degree = min(3, k - 1)
        # the frame's abscissa (v_y, −v_x) is +x here, its ordinate v is +y
        coef = np.linalg.lstsq(np.vander(s, degree + 1, increasing=True), b, rcond=None)[0]
        want = np.array([1.0, coef[1]]) / np.hypot(1.0, coef[1])
        np.testing.assert_allclose(t, want, atol=1e-9)


def test_boundary_tangent_of_repeated_points_drops_the_degree_they_cannot_fix():
    # 5 points at 2 abscissae fix only a line: its slope, as the minimum-norm fit's
    pts = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.5], [1.0, 0.5], [1.0, 0.5]])
    t = boundary_tangents([pts], np.array([[0.0, -2.0]]))[0]
    want = np.array([-1.0, -0.5]) / np.hypot(1.0, 0.5)  # abscissa (−1, 0), ordinate (0, −1)
    np.testing.assert_allclose(t, want, atol=1e-9)


def test_boundary_points_do_not_mix_in_a_second_obstacle():
    near = wall(1.0, -1.0, 1.0)[:, :2]
    other = wall(3.0, -1.0, 1.0)[:, :2]
    pts = np.concatenate([near, other])
    idx = boundary_points([pts], [4], 20, gap=0.5)[0]
    assert set(idx.tolist()) <= set(range(len(near)))
    assert len(idx) == len(near)


# --- heuristic wander (§3.2.3.4) ------------------------------------------------------------


def test_wander_angle_is_uniform_in_theta_max_and_quantised_to_theta_res():
    rng = np.random.default_rng(3)
    tmax, tres = math.radians(45), math.radians(5)
    a = np.array([quantised_angle(rng, tmax, tres) for _ in range(4000)])
    k = a / tres
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert a.max() <= tmax + 1e-12 and a.min() >= -tmax - 1e-12
    assert len(np.unique(np.round(k))) == 19  # every multiple −9…9 is drawn
    assert abs(a.mean()) < 0.03


def test_heuristic_wander_holds_its_direction_for_the_dwell_time():
    hw = heuristic_wander(
        T1["heuristic_wander"],
        np.random.default_rng(0),
        math.radians(60),
        math.radians(10),
        dwell=4.0,
    )
    first = hw.respond(Stimulus(perception(t=0.0)))
    assert np.linalg.norm(first.force) == pytest.approx(40.0)
    held = hw.respond(Stimulus(perception(heading_deg=90.0, t=3.9)))
    np.testing.assert_allclose(held.force, first.force)
    fresh = hw.respond(Stimulus(perception(heading_deg=90.0, t=4.0)))
    turn = math.degrees(math.atan2(fresh.force[1], fresh.force[0])) - 90.0  # from the new heading
    assert abs(turn) <= 60.0 + 1e-9
    assert turn / 10.0 == pytest.approx(round(turn / 10.0), abs=1e-9)


def test_wander_direction_is_rotated_about_the_terrain_normal():
    n = np.array([0.0, math.sin(0.3), math.cos(0.3)])  # tilted terrain
    heading = np.array([1.0, 0.0, 0.0])
    w = rotate_about(heading, n, math.radians(40))
    assert abs(np.dot(w, n)) < 1e-12  # stays in the tangent plane
    assert np.dot(w, heading) == pytest.approx(math.cos(math.radians(40)))
    hw = heuristic_wander(
        T1["heuristic_wander"], np.random.default_rng(1), math.radians(45), math.radians(5), 5.0
    )
    out = hw.respond(Stimulus(perception(terrain_normal=n)))
    assert abs(np.dot(out.force, n)) < 1e-9


# --- physical situation (§3.2.4) and state evaluation (§3.2.2.8) ----------------------------


def _situation(**kw) -> SituationRow:
    """A swarm of one robot's physical situation (n = 1)."""
    args = dict(
        window=5.0,
        distance=0.5,
        slip_speed=0.5,
        escape_time=3.0,
        noise=(10.0, 10.0, 10.0),
        wheel_radius=0.1,
    )
    return SwarmSituation(1, rngs=[np.random.default_rng(0)], **(args | kw)).row(0)


def test_robot_that_does_not_move_is_detected_stuck_and_gets_bounded_noise():
    ps = _situation()
    states = [
        ps.update(perception(pos=(0.005 * k, 0.0), t=0.1 * k), exempt=False) for k in range(52)
    ]
    onset = [k for k, s in enumerate(states) if s.onset]
    assert onset == [50]  # the first tick the 5 s window is full
    s = states[50]
    assert s.stuck == LOCAL_MINIMUM
    assert np.all(np.abs(s.noise) <= 10.0) and np.any(s.noise)
    assert states[49].stuck == NOT_STUCK and not np.any(states[49].noise)
    later = [
        ps.update(perception(pos=(1.0, 0.0), t=5.0 + 0.1 * k), exempt=False) for k in range(1, 40)
    ]
    assert later[25].stuck == LOCAL_MINIMUM and later[32].stuck == NOT_STUCK  # escape lasts 3 s


def test_wheels_turning_without_motion_is_physical_stuck_and_moving_robot_is_not_stuck():
    ps = _situation()
    spin = np.array([20.0, 20.0])  # 2 m/s at the rim
    s = [ps.update(perception(t=0.1 * k, wheel_speeds=spin), exempt=False) for k in range(51)]
    assert s[-1].stuck == PHYSICAL_STUCK
    moving = _situation()
    s2 = [
        moving.update(perception(pos=(0.2 * k, 0.0), t=0.1 * k), exempt=False) for k in range(200)
    ]
    assert all(x.stuck == NOT_STUCK for x in s2)
    holding = _situation()
    s3 = [holding.update(perception(t=0.1 * k), exempt=True) for k in range(200)]
    assert all(x.stuck == NOT_STUCK for x in s3)


def test_state_evaluation_raises_the_bus_lines_from_the_physical_situation():
    def lines(hold, verdict, was_holding=False):
        return bus_lines(
            np.array([hold]),
            np.array([verdict.stuck]),
            np.array([verdict.onset]),
            np.array([was_holding]),
            unit_mask([ADAPTIVE]),
        )

    free = _situation().update(perception(), exempt=False)
    b = lines(True, free)
    assert {TARGET, COMMUNICATION, HEURISTIC} <= b.names("suppress")
    assert b.names("inhibit") == {ADAPTIVE}
    released = lines(False, free, was_holding=True)
    assert released.names("reset") == {ADAPTIVE, HEURISTIC} and not released.names("suppress")
    ps = _situation(window=0.2)
    stuck = [ps.update(perception(t=0.1 * k), exempt=False) for k in range(3)][-1]
    b2 = lines(False, stuck)
    assert {TARGET, COMMUNICATION, ADAPTIVE} <= b2.names("inhibit")
    assert HEURISTIC in b2.names("reset")


# --- field kernels inside the behaviors -----------------------------------------------------


def test_obstacle_avoidance_away_from_the_tangential_reach_is_the_repulsive_field_alone():
    rep, tan = T1["obstacle_repulsive"], T1["obstacle_tangential"]  # tangential zero from 4 m
    oa = ObstacleAvoidance(rep, tan)
    pts = wall(5.0, -2.0, 2.0)
    out = oa.respond(Stimulus(perception(heading_deg=30.0, obstacle_points=pts)))
    np.testing.assert_allclose(out.force, [-force_magnitude(5.0, rep), 0.0, 0.0], atol=1e-12)
    assert out.triggered and out.info == {
        "nearest": 5.0,
        "particles": float(len(pts)),
        "tangential": 0.0,
    }
    beyond = oa.respond(Stimulus(perception(obstacle_points=wall(9.5, -1.0, 1.0))))  # x3 = 9 m
    assert not beyond.triggered and not np.any(beyond.force)
    assert beyond.info["nearest"] == 9.5


def test_an_obstacle_pushes_as_hard_however_finely_its_particles_sample_it():
    oa = ObstacleAvoidance(T1["obstacle_repulsive"], T1["obstacle_tangential"])
    coarse = oa.respond(Stimulus(perception(obstacle_points=wall(3.0, -1.0, 1.0, step=0.5))))
    fine = oa.respond(Stimulus(perception(obstacle_points=wall(3.0, -1.0, 1.0, step=0.1))))
    expected = [-force_magnitude(3.0, T1["obstacle_repulsive"]), 0.0, 0.0]
    np.testing.assert_allclose(coarse.force, expected, atol=1e-9)
    np.testing.assert_allclose(fine.force, expected, atol=1e-9)


def test_two_obstacles_either_side_of_a_passage_push_as_two():
    # walls 1.5 m left and right of a robot heading along the passage (+x): their pushes
    # across it cancel; moved 0.5 m towards the left wall, the net push is the difference of eq. (1) at
    # 1.0 and 2.0 m, towards the passage's middle
    rep = T1["obstacle_repulsive"]
    oa = ObstacleAvoidance(rep, T1["obstacle_tangential"])

    def side(y):  # a wall along x at ordinate y, as the fan meets it (in ray order)
        x = np.arange(-1.0, 1.01, 0.25) if y < 0 else np.arange(1.0, -1.01, -0.25)
        return np.stack([x, np.full_like(x, y), np.zeros_like(x)], axis=1)

    both = np.concatenate([side(-1.5), side(1.5)])
    centred = oa.respond(Stimulus(perception(heading_deg=0.0, obstacle_points=both)))
    assert centred.force[1] == pytest.approx(0.0, abs=1e-9)  # along x: the tangential push
    shifted = oa.respond(Stimulus(perception(pos=(0.0, 0.5), obstacle_points=both)))
    expected = force_magnitude(1.0, rep) - force_magnitude(2.0, rep)
    # the nearer wall also adds its tangential push along x; across, the difference stands
    assert shifted.force[1] == pytest.approx(-expected, rel=1e-9)


def test_obstacle_groups_split_particles_at_gaps_and_close_the_fan_circle():
    # one robot: particles in ray order; a 3 m jump starts a second obstacle, and the last
    # particle lies next to the first (the fan is a full circle)
    # (robot at the origin, 32 rays: one surface's particles may lie 0.29 m apart per m of
    # range, at least 1 m)
    pts = np.array([[2.0, 0.0], [2.0, 0.5], [2.0, 3.5], [2.0, 4.0], [2.0, -0.5]])
    groups = obstacle_groups(pts, np.zeros(5, dtype=np.intp), np.zeros((1, 2)), 1.0, 32)
    assert groups.tolist() == [0, 0, 1, 1, 0]
    # a 1.2 m step between particles 5 m away is one surface; 2 m is two obstacles
    far = np.array([[5.0, 0.0], [5.0, 1.2], [5.0, 3.2]])
    groups = obstacle_groups(far, np.zeros(3, dtype=np.intp), np.zeros((1, 2)), 1.0, 32)
    assert groups.tolist() == [0, 0, 1]
    # a second robot's particles never join the first robot's obstacles
    two = obstacle_groups(
        np.array([[0.0, 0.0], [0.1, 0.0]]), np.array([0, 1]), np.zeros((2, 2)), 1.0, 32
    )
    assert two.tolist() == [0, 1]


def test_robot_separation_is_quiet_when_every_robot_is_beyond_rsdsr():
    rs = RobotSeparation(T1["robot_separation"], rsdsr=5.0)
    robots = ((1, [6.0, 0.0, 0.0], 6.0), (2, [0.0, -5.5, 0.0], 5.5))
    out = rs.respond(Stimulus(perception(robots=RobotDetections.of(*robots))))
    assert not out.triggered and not np.any(out.force) and out.info == {}
    near = RobotDetections.of(*robots, (3, [0.0, 1.0, 0.0], 1.0))
    out = rs.respond(Stimulus(perception(robots=near)))
    assert out.info == {"nearest": 1.0, "count": 1.0}
    np.testing.assert_allclose(out.force, [0.0, -40.0, 0.0])  # F1 inside x1 = 2 m


def test_target_reaching_at_the_goal_itself_gives_no_force():
    tr = TargetReaching(T1["target_reaching"])
    out = tr.respond(Stimulus(perception(pos=(1.0, 1.0)), target_goal=np.array([1.0, 1.0, 0.0])))
    assert not out.triggered and not np.any(out.force) and out.info == {"distance": 0.0}


def test_physical_situation_slip_is_the_mean_absolute_rim_speed_over_the_window():
    # Wheels (-2, 4) rad/s on 0.1 m wheels: mean absolute rim speed 0.3 m/s (signed: 0.05).
    wheels = np.array([-2.0, 4.0])

    def verdict(slip_speed):
        ps = _situation(slip_speed=slip_speed)
        return [ps.update(perception(t=0.1 * k, wheel_speeds=wheels), False) for k in range(51)]

    assert verdict(0.29)[-1].stuck == PHYSICAL_STUCK and verdict(0.29)[-1].onset
    assert verdict(0.31)[-1].stuck == LOCAL_MINIMUM
