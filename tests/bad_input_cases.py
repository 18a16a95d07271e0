"""The bad-input cases of issue 15, as a table: each must end in exit 2 with one ``error:``
line naming its source (the file, ``--set`` or ``--out``) and the dotted key.

Used by tests/test_bad_input.py (in-process, through ``mjswarm.cli.main``) and runnable as a
script against any checkout, each case in a subprocess with a time and memory limit
(``python tests/bad_input_cases.py``: prints one line per case and the count of cases that
gave a traceback, a wrong exit code or a hang).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

SHORT = "run.duration=0.5"  # keeps a case that is (wrongly) accepted from running an hour


@dataclass(frozen=True)
class Case:
    """``sets``: ``--set`` values; ``toml``: a scenario file's text (None: the default);
    ``mesh``: an OBJ file's text written beside it as ``terrain.obj``; ``args``: further CLI
    arguments; ``source``: what the error line must name (``"FILE"`` = the scenario file);
    ``key``: the dotted key it must name."""

    name: str
    source: str
    key: str
    sets: tuple[str, ...] = ()
    toml: str | bytes | None = None
    mesh: str | None = None
    args: tuple[str, ...] = ()
    short: bool = field(default=True)

    def argv(self, tmp: Path) -> list[str]:
        """The ``mjswarm`` arguments for this case, its files written under ``tmp``."""
        argv = ["run"]
        if self.toml is not None:
            path = tmp / f"{self.name}.toml"
            if isinstance(self.toml, bytes):
                path.write_bytes(self.toml)
            else:
                path.write_text(self.toml)
            argv.append(str(path))
        if self.mesh is not None:
            (tmp / "terrain.obj").write_text(self.mesh)
        for s in self.sets + ((SHORT,) if self.short else ()):
            argv += ["--set", s]
        if "--out" not in self.args:
            argv += ["--out", str(tmp / "out")]
        return [*argv, *self.args, "--quiet"]

    def expected_source(self, tmp: Path) -> str:
        return str(tmp / f"{self.name}.toml") if self.source == "FILE" else self.source


def _nested(depth: int) -> str:
    return "x = " + "{a = " * depth + "1" + "}" * depth + "\n"


_TALL_MESH = """\
v -1 -1 0
v 101 -1 0
v 101 101 1000000000
v -1 101 0
f 1 2 3
f 1 3 4
"""

CASES: tuple[Case, ...] = (
    Case("duration_inf", "--set", "run.duration", ("run.duration=inf",), short=False),
    Case("duration_1e12", "--set", "run.duration", ("run.duration=1e12",), short=False),
    Case("world_size_inf", "--set", "world.size", ("world.size=inf",)),
    Case("world_size_1e5", "--set", "world.size", ("world.size=1e5",)),
    Case("world_size_1e12", "--set", "world.size", ("world.size=1e12",)),
    Case(
        "resolution_1e-6", "--set", "world.terrain.resolution", ("world.terrain.resolution=1e-6",)
    ),
    Case(
        "hills_1e8",
        "--set",
        "world.terrain.hills",
        ('world.terrain.kind="hills"', "world.terrain.hills=100000000"),
    ),
    Case(
        "obstacle_yaw_inf",
        "FILE",
        "world.obstacles.items[0].yaw",
        toml="[[world.obstacles.items]]\nposition = [50.0, 70.0]\nyaw = inf\n",
    ),
    Case(
        "density_059_30m",
        "--set",
        "world.obstacles.density",
        (
            "world.obstacles.density=0.59",
            "world.obstacles.min_size=30",
            "world.obstacles.max_size=30",
        ),
    ),
    Case(
        "regional_outside_world",
        "--set",
        "tasks.region",
        ('tasks.deployment="regional"', "tasks.region=[200.0, 200.0, 300.0, 300.0]"),
    ),
    Case(
        "regional_inside_an_obstacle",
        "--set",
        "tasks.region",
        (
            'tasks.deployment="regional"',
            "tasks.region=[75.0, 75.0, 85.0, 85.0]",
            "tasks.min_separation=0.0",
            "world.obstacles.items=[{position=[80.0, 80.0], size=[30.0, 30.0]}]",
        ),
    ),
    Case("psr_1e308", "--set", "sensors.psr", ("sensors.psr=1e308",)),
    Case("psr_inf", "--set", "sensors.psr", ("sensors.psr=inf",)),
    Case(
        "sensor_noise_magnitude_inf",
        "--set",
        "faults[0].magnitude",
        ('faults=[{kind="sensor_noise", magnitude=inf}]',),
    ),
    Case("seed_5000_digits", "--set", "run.seed", ("run.seed=" + "7" * 5000,)),
    Case("seed_5000_digits_file", "FILE", "digits", toml="[run]\nseed = " + "7" * 5000 + "\n"),
    Case("nested_500_inline_tables", "FILE", "nested", toml=_nested(500)),
    Case("nested_500_tables", "FILE", "a.a.a", toml="[" + ".".join(["a"] * 500) + "]\nb = 1\n"),
    Case("nul_in_name", "FILE", "name", toml='name = "a\\u0000b"\n'),
    Case(
        "mesh_z_1e9",
        "FILE",
        "world.terrain.mesh",
        toml='[world.terrain]\nkind = "mesh"\nmesh = "terrain.obj"\n',
        mesh=_TALL_MESH,
    ),
    Case(
        "tasks_count_200000",
        "--set",
        "tasks.specs[0].count",
        ('tasks.specs=[{kind="uncorrelated", count=200000}]',),
    ),
    Case(
        "tasks_count_500",
        "--set",
        "tasks.min_separation",
        ('tasks.specs=[{kind="uncorrelated", count=500}]',),
    ),
    Case(
        "obstacle_position_inf",
        "--set",
        "world.obstacles.items[0].position",
        ("world.obstacles.items=[{position=[inf, 10.0]}]",),
    ),
    Case(
        "obstacle_position_1e30",
        "--set",
        "world.obstacles.items[0].position",
        ("world.obstacles.items=[{position=[1e30, 1e30]}]",),
    ),
    Case(
        "request_fitness_inf",
        "--set",
        "allocation.request_fitness",
        ("allocation.request_fitness=inf",),
    ),
    Case(
        "waypoint_at_infinity",
        "--set",
        "controller.waypoints[0]",
        ('controller.name="waypoint"', "controller.waypoints=[[inf, 10.0]]"),
    ),
    Case("out_empty", "--out", "", args=("--out", "")),
    Case("bom", "FILE", "BOM", toml=b"\xef\xbb\xbfname = 'x'\n"),
)


def _run_all() -> None:  # pragma: no cover - a measuring script, not a test
    import resource
    import subprocess
    import sys
    import tempfile

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))

    only = set(sys.argv[1:])  # case names (default: all)
    cases = [c for c in CASES if not only or c.name in only]
    bad = 0
    for case in cases:
        with tempfile.TemporaryDirectory() as d:
            argv = case.argv(Path(d))
            try:
                proc = subprocess.run(
                    [sys.executable, "-m", "mjswarm", *argv],
                    capture_output=True,
                    text=True,
                    timeout=60,
                    preexec_fn=limit,
                    cwd=d,
                )
            except subprocess.TimeoutExpired:
                bad += 1
                print(f"{case.name:30s} HANG (> 60 s)")
                continue
            lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
            tb = "Traceback" in proc.stderr
            ok = proc.returncode == 2 and len(lines) == 1 and not tb
            bad += not ok
            last = (proc.stderr.strip().splitlines() or [""])[-1][:110]
            verdict = "ok " if ok else ("TRACEBACK" if tb else f"EXIT {proc.returncode}")
            print(f"{case.name:30s} {verdict:9s} {last}")
    print(f"{bad} of {len(cases)} cases: traceback, hang or wrong exit code")


if __name__ == "__main__":
    _run_all()
