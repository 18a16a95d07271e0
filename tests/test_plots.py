"""The run log and `mjswarm plot`: figures drawn later from a finished run's files, skipped
(with a note) where the run lacks their data."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread
from matplotlib.patches import Circle, Polygon

from mjswarm.cli import main
from mjswarm.record.plots import (
    fitness_sum_excluding_distance,
    make_figures,
    plot_fitness,
    plot_paths,
    plot_tasks,
)
from mjswarm.record.run_data import RunData, load_run, scenario_title
from mjswarm.record.run_log import ROBOT_STATES, RunLog, VisitMap
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand

# A U-shaped obstacle (3 boxes) and a cylinder; robots at the centre facing +x, no walls.
BASE = [
    "swarm.count=2",
    "swarm.start_yaw=0.0",
    "world.obstacles.walls=false",
    'world.obstacles.items=[{shape="concave", position=[70.0, 50.0], size=[8.0, 8.0]},'
    ' {shape="cylinder", position=[30.0, 70.0], size=[3.0, 3.0]}]',
]


class Scripted:
    """Drives forward; robot 0 is a manager. Fitness: trf = 0.1·tick, coverage = 0.05·tick,
    constant oas, cff, oaf and distance."""

    def __init__(self, robot_id: int, wheels: float = 5.0) -> None:
        self.robot_id, self.k, self.wheels = robot_id, 0, wheels

    def step(self, perception, inbox=()):
        self.k += 1
        fitness = {"trf": 0.1 * self.k, "oas": 0.2, "coverage": 0.05 * self.k, "cff": 0.3, "oaf": 0.1,
                   "distance": 5.0}  # fmt: skip
        return ControlOutput(WheelCommand(self.wheels, self.wheels), role="manager" if self.robot_id == 0 else "free",
                             fitness=fitness, activity={"wander": 1.0})  # fmt: skip


class Still:
    def step(self, perception, inbox=()):
        return ControlOutput(WheelCommand(0.0, 0.0))


def _finished_run(tmp_path, overrides=(), controller=Scripted, duration=3.0):
    out = tmp_path / "run"
    sim = Simulation(default_scenario(BASE + list(overrides)), controller_factory=lambda i, s, d, r: controller(i),
                     recorders=[RunLog(out)])  # fmt: skip
    result = sim.run(duration)
    sim.save_outputs(out, result)
    return out, sim


def test_plot_command_draws_every_figure_from_a_finished_run(tmp_path, capsys):
    out, _ = _finished_run(tmp_path)
    assert main(["plot", str(out)]) == 0
    names = ("paths.png", "coverage_map.png", "fitness.png", "tasks.png")
    for name in names:
        img = imread(out / "figures" / name)
        assert img.shape[0] > 300 and img.shape[1] > 300 and img[..., :3].std() > 0.05, name
    assert capsys.readouterr().out.split() == [str(out / "figures" / n) for n in names]


def test_figures_the_run_lacks_are_skipped_with_a_note(tmp_path):
    out, _ = _finished_run(tmp_path, ["tasks.specs=[]"], controller=lambda i: Still())
    report = make_figures(out)
    assert [p.name for p in report.written] == ["paths.png", "coverage_map.png"]
    assert any(n.startswith("fitness.png skipped") for n in report.notes)
    assert any(n.startswith("tasks.png skipped") for n in report.notes)
    assert not (out / "figures" / "fitness.png").exists()


def test_paths_figure_draws_each_robot_path_and_every_obstacle(tmp_path):
    out, sim = _finished_run(tmp_path)
    data = load_run(out)
    ax = plot_paths(data).axes[0]
    _, poses = sim.trajectory_array()
    for i in range(2):
        (line,) = [ln for ln in ax.lines if ln.get_label() == f"robot {i}"]
        np.testing.assert_allclose(line.get_xydata(), poses[:, i, :2])
    assert poses[-1, 0, 0] - poses[0, 0, 0] > 1.0  # the robots really drove
    assert sum(isinstance(p, Polygon) for p in ax.patches) == 3  # the U's three boxes
    assert sum(isinstance(p, Circle) for p in ax.patches) == 1


def test_run_log_samples_every_stride_with_states_and_fitness(tmp_path):
    out, sim = _finished_run(tmp_path, ["tasks.specs=[]"])
    data = load_run(out)
    log, meta = data.log, data.meta
    np.testing.assert_allclose(log["time"], [1.0, 2.0, 3.0])
    assert log["speed"].shape == (3, 2) and log["speed"][-1] == pytest.approx(
        np.linalg.norm(sim.backend.state().velocity[:, :2], axis=1))  # fmt: skip
    assert np.all(np.diff(log["energy"], axis=0) > 0)  # driving costs energy
    assert [ROBOT_STATES[c] for c in log["state"][-1]] == ["manager", "free"]
    assert meta["fitness_terms"] == ["trf", "oas", "coverage", "cff", "oaf", "distance"]
    np.testing.assert_allclose(log["fitness"][:, 0, 0], [1.0, 2.0, 3.0])  # trf = 0.1 · tick
    assert meta["activity_names"] == ["wander"] and "tasks_completed" in meta["lacks"]
    assert log["obstacles"].shape == (4, 7) and log["region"].tolist() == [0.0, 0.0, 100.0, 100.0]


def test_coverage_map_takes_an_entry_per_robot_every_update_period(tmp_path):
    out, sim = _finished_run(
        tmp_path, ["tasks.specs=[]"], controller=lambda i: Still(), duration=2.0
    )
    log = load_run(out).log
    visits = log["coverage_visits"]
    # 2 robots standing in the centre cell (Fig 60's 9 × 9 grid: 11.1 m cells), an entry each at
    # t = 0, 0.5, ..., 2.0 s
    assert visits.shape == (9, 9)
    cells = VisitMap.for_sim(sim).grid.ij(sim.backend.state().position)
    assert cells.tolist() == [[4, 4], [4, 4]]
    assert visits[4, 4] == 2 * 5 and visits.sum() == 10
    assert log["coverage"][-1] == pytest.approx(np.count_nonzero(visits) / visits.size)


def test_sum_of_fitness_excludes_distance(tmp_path):
    out, _ = _finished_run(tmp_path, ["tasks.specs=[]"])
    data = load_run(out)
    k = np.array([10.0, 20.0, 30.0])  # ticks at the samples
    expected = (0.1 * k + 0.2 + 0.05 * k) - (0.3 + 0.1)  # F_success − F_failure, no F_d
    np.testing.assert_allclose(fitness_sum_excluding_distance(data)[:, 0], expected)


def test_tasks_figure_shows_totals_and_percentages():
    t = np.array([100.0, 200.0, 300.0])
    done = np.array([[1, 0], [2, 2], [3, 5]])
    log = {
        "time": t,
        "tasks_completed": done,
        "fitness": np.zeros((3, 2, 0)),
        "state": np.zeros((3, 2), int),
    }
    meta = {"fitness_terms": [], "robot_states": list(ROBOT_STATES)}
    data = RunData({}, None, t, np.zeros((3, 2, 4)), log, meta)
    fig = plot_tasks(data)
    assert len(fig.axes) == 2  # no fitness: no sum-of-fitness panel
    (total,) = [ln for ln in fig.axes[0].lines if ln.get_label() == "total"]
    np.testing.assert_allclose(total.get_ydata(), [1, 4, 8])
    pct = np.array([ln.get_ydata() for ln in fig.axes[1].lines[:2]])
    np.testing.assert_allclose(pct.sum(axis=0), 100.0)
    np.testing.assert_allclose(pct[1], [0.0, 50.0, 62.5])


def test_figures_name_the_scenario_that_ran(tmp_path):
    out, _ = _finished_run(tmp_path, ["world.obstacles.density=0.02"])
    data = load_run(out)
    title = scenario_title(data)
    assert title.startswith("table11-default with ") and "world.obstacles.density=0.02" in title
    data.scenario["source"] = "/some/where/obstacle_dense.toml"
    data.scenario["name"] = "obstacle-dense"
    assert scenario_title(data) == "obstacle-dense (obstacle_dense.toml)"
    fig = plot_paths(data)
    assert "obstacle-dense (obstacle_dense.toml)" in fig.axes[0].get_title()


def test_fitness_figure_titles_terms_in_full_and_draws_gaps_as_points(tmp_path):
    out, _ = _finished_run(tmp_path, ["tasks.specs=[]"])
    data = load_run(out)
    k = data.meta["fitness_terms"].index("distance")
    data.log["fitness"][::2, 0, k] = np.nan  # defined only at every other sample
    fig = plot_fitness(data)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    titles = [ax.get_title() for ax in axes]
    assert "target reaching frequency" in titles and "communication failure frequency" in titles
    assert "obstacle avoidance success" in titles and all(ax.get_ylabel() for ax in axes)
    dist = axes[data.meta["fitness_terms"].index("distance")]
    for line in dist.lines:
        y = np.asarray(line.get_ydata(), dtype=float)
        assert np.isfinite(y).all()  # no NaN-broken line
    gappy = [ln for ln in dist.lines if ln.get_label() == "robot 0"][0]
    assert gappy.get_linestyle() == "None" and gappy.get_marker() == "."
    # every panel on one time axis
    assert len({ax.get_xlim() for ax in axes}) == 1


def test_tasks_panels_share_one_time_axis():
    t = np.array([100.0, 200.0, 300.0])
    log = {"time": t, "tasks_completed": np.array([[0, 0], [0, 2], [3, 5]]),
           "fitness": np.zeros((3, 2, 0)), "state": np.zeros((3, 2), int)}  # fmt: skip
    meta = {"fitness_terms": [], "robot_states": list(ROBOT_STATES)}
    fig = plot_tasks(RunData({}, None, t, np.zeros((3, 2, 4)), log, meta))
    assert fig.axes[0].get_xlim() == fig.axes[1].get_xlim() == (0.0, 300.0)


def test_paths_show_every_terrain_cell_even_at_the_minimum_height(tmp_path):
    out, _ = _finished_run(
        tmp_path,
        ["world.terrain.kind='hills'", "world.terrain.hills=1", "world.terrain.hill_radius=25.0"],
    )
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = plot_paths(load_run(out))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    ax = fig.axes[0]
    (x0, y0), (x1, y1) = ax.transData.transform([(5, 5), (95, 95)])
    h = img.shape[0]
    inside = img[int(h - y1) : int(h - y0), int(x0) : int(x1)]
    white = (inside.min(axis=2) >= 250).mean()
    assert white < 0.002  # neither the flat ground nor the hilltop is left white


def test_robot_colours_match_across_figures(tmp_path):
    from mjswarm.record.colors import robot_color

    out, _ = _finished_run(tmp_path, ["tasks.specs=[]"])
    data = load_run(out)
    for fig in (plot_paths(data), plot_fitness(data)):
        for i in range(data.n):
            lines = [ln for ax in fig.axes for ln in ax.lines if ln.get_label() == f"robot {i}"]
            assert lines and all(ln.get_color() == robot_color(i) for ln in lines)
