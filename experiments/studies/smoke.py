"""``smoke``: the physics core alone (the waypoint controller, no tasks) over a few swarm sizes.

Quick and independent of the behavior brain's tuning, it is what the runner's own tests
(backends, resume, reports) sweep. Summary keys used: ``robots[].distance_m``, ``robots[].energy_j``,
``robots[].collisions``.
"""

from __future__ import annotations

from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import robots_mean, robots_sum

SMOKE = Experiment(
    name="smoke",
    description="physics-core check: robots drive to a waypoint; distance, energy, collisions vs swarm size",
    section="runner check",
    overrides=(
        "world.size=20.0",
        'controller.name="waypoint"',
        "controller.waypoints=[[15.0, 15.0]]",
        "tasks.specs=[]",
    ),
    parts=(
        Part("drive", axes=(Axis("count", (1, 2, 3), key="swarm.count", scaled={"tiny": (1, 2)}),)),
    ),
    metrics=(
        Metric("distance_m", robots_mean("distance_m"), "m", "mean distance driven per robot"),
        Metric("energy_j", robots_mean("energy_j"), "J", "mean wheel energy per robot"),
        Metric("collisions", robots_sum("collisions"), "", "chassis contact events, all robots"),
    ),
    report=(
        ReportKey("distance_m", "distance_m", unit="m"),
        ReportKey("energy_j", "energy_j", unit="J"),
        ReportKey("collisions", "collisions"),
    ),
    scales={
        "tiny": Scale(2, ("run.duration=0.5",)),
        "small": Scale(4, ("run.duration=10.0",)),
        "full": Scale(10, ("run.duration=60.0",)),
    },
)
