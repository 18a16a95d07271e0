"""``mjswarm validate``: the statistics of the validation table checked on hand-made results
(values computed by hand, below), and a tiny end-to-end validation through the command line."""

from __future__ import annotations

import json
import math

import pytest

from experiments import validate
from experiments.validation import compare, estimate, evaluate
from experiments.validation_rows import (
    CurveRow,
    OrderRow,
    RatioRow,
    Sample,
    ValueRow,
    at_least,
    samples,
)
from experiments.validation_table import ROWS, STUDIES, STUDY_SCALES
from mjswarm.cli import build_parser

ROW = {r.id: r for r in ROWS}
T_975 = {1: 12.706205, 2: 4.302653, 3: 3.182446}  # Student's t, 97.5 % quantile, by dof


def _rows(part_values: dict[str, list[float]], metric: str = "fairness", **extra) -> list[dict]:
    """results rows: one per value, seeds 0, 1, … within each part."""
    out = []
    for part, values in part_values.items():
        for seed, v in enumerate(values):
            out.append({"part": part, "seed": seed, "status": "ok", metric: v, **extra})
    return out


def test_estimate_is_the_mean_and_students_t_interval_over_seeds():
    e = estimate([1.0, 2.0, 3.0, 4.0, math.nan])
    half = T_975[3] * math.sqrt(5.0 / 3.0) / 2.0  # s = sqrt(5/3), sem = s / sqrt(4)
    assert e.mean == pytest.approx(2.5) and (e.n, e.runs) == (4, 5)
    assert (e.low, e.high) == pytest.approx((2.5 - half, 2.5 + half))
    one = estimate([7.0])
    assert one.mean == 7.0 and one.low is None and one.high is None
    assert estimate([math.nan, math.nan]).mean is None


def test_a_value_row_passes_inside_its_tolerance_and_fails_outside():
    row = ROW["6.5.1.1.fairness_free"]  # ≤ 0.03
    good = evaluate(row, {"fairness": _rows({"obstacle_free": [0.02, 0.025, 0.03]})})
    bad = evaluate(row, {"fairness": _rows({"obstacle_free": [0.03, 0.04]})})
    assert good.verdict == "PASS" and good.value.mean == pytest.approx(0.025)
    assert bad.verdict == "FAIL" and bad.value.mean == pytest.approx(0.035)
    assert evaluate(row, {"fairness": []}).verdict == "n/a"
    nan = evaluate(row, {"fairness": _rows({"obstacle_free": [math.nan]})})
    assert nan.verdict == "FAIL" and nan.value.runs == 1  # runs without a value fail


TABLE16_PASS = {
    "all_six": [0.020, 0.022, 0.024],  # mean 0.022, CI ± 4.302653 · 0.002 / √3 = ± 0.00497
    "coverage_only": [0.024, 0.026, 0.028],  # overlaps all six: allowed, thesis ratio 1.35
    "distance_only": [0.040, 0.042, 0.044],
    "trf_only": [0.080, 0.082, 0.084],
}


def test_table16_ordering_needs_rising_means_and_apart_cis_where_the_thesis_gap_is_large():
    row = ROW["table16.ordering"]
    ok = evaluate(row, {"fairness": _rows(TABLE16_PASS)})
    assert ok.verdict == "PASS", ok.why
    half = T_975[2] * 0.002 / math.sqrt(3)
    terms = dict(ok.terms)
    assert (terms["all six"].low, terms["all six"].high) == pytest.approx(
        (0.022 - half, 0.022 + half)
    )
    # distance only at 0.030 ± 0.00497 still rises after coverage only (0.026), but its CI
    # meets all six's (0.0270 > 0.0250), where the thesis's gap is 0.0439 / 0.0217 = 2.0×
    close = dict(TABLE16_PASS, distance_only=[0.028, 0.030, 0.032])
    out = evaluate(row, {"fairness": _rows(close)})
    assert out.verdict == "FAIL" and "all six" in out.why and "distance only" in out.why
    swapped = dict(TABLE16_PASS, coverage_only=[0.05, 0.05, 0.05])
    out = evaluate(row, {"fairness": _rows(swapped)})
    assert out.verdict == "FAIL" and "≥" in out.why
    single = {p: v[:1] for p, v in TABLE16_PASS.items()}
    out = evaluate(row, {"fairness": _rows(single)})
    assert out.verdict == "FAIL" and "n < 2" in out.why


def test_ordering_without_a_large_thesis_gap_needs_only_rising_means():
    row = ROW["tables8-9.adaptive_faster"]  # 500.6 vs 704.3: 1.41×, no CI condition
    runs = [
        {"wander": w, "seed": 0, "status": "ok", "coverage_time_s": t}
        for w, t in (("adaptive", 600.0), ("heuristic", 650.0))
    ]
    assert evaluate(row, {"coverage-time": runs}).verdict == "PASS"  # n = 1: no CI needed
    runs[0]["coverage_time_s"] = 700.0
    assert evaluate(row, {"coverage-time": runs}).verdict == "FAIL"


def test_ratio_row_pairs_runs_by_seed():
    row = RatioRow(
        "r",
        "§0",
        "q",
        Sample("fairness", "task_rate_hz", {"part": "dense"}),
        Sample("fairness", "task_rate_hz", {"part": "free"}),
        None,
        at_least(0.6),
    )
    rows = _rows({"dense": [0.01, 0.012], "free": [0.02, 0.016, 0.03]}, metric="task_rate_hz")
    out = evaluate(row, {"fairness": rows})
    # seeds 0 and 1 pair: 0.5 and 0.75; seed 2 has no dense run
    assert out.value.mean == pytest.approx(0.625) and out.value.n == 2
    half = T_975[1] * 0.125  # s = 0.25 / √2, sem = s / √2 = 0.125
    assert (out.value.low, out.value.high) == pytest.approx((0.625 - half, 0.625 + half))
    assert out.verdict == "PASS"


def test_curve_rows_find_the_minimum_and_the_trend_over_the_axis():
    fig72 = ROW["fig72.min_at_to_cov_270_400"]
    rows = [
        {"part": "regional5", "to_cov_s": x, "seed": s, "status": "ok", "reaching_time_s": v}
        for x, vals in ((100.0, [300.0, 320.0]), (300.0, [200.0, 210.0]), (600.0, [250.0]))
        for s, v in enumerate(vals)
    ]
    out = evaluate(fig72, {"target-reaching": rows})
    assert out.verdict == "PASS" and out.x == 300.0 and out.value.mean == pytest.approx(205.0)
    rows[2]["reaching_time_s"] = rows[3]["reaching_time_s"] = 400.0  # now 600 s is the minimum
    assert evaluate(fig72, {"target-reaching": rows}).x == 600.0
    falls = CurveRow("c", "§0", "q", fig72.sample, "to_cov_s", "falls", "falls")
    assert evaluate(falls, {"target-reaching": rows}).verdict == "PASS"  # 250 < 310
    rises = CurveRow("c", "§0", "q", fig72.sample, "to_cov_s", "rises", "rises")
    assert evaluate(rises, {"target-reaching": rows}).verdict == "FAIL"
    assert evaluate(falls, {"target-reaching": rows[:2]}).verdict == "n/a"  # one axis value


def test_mujoco_differs_from_kinematic_only_when_the_welch_interval_excludes_zero():
    row = ROW["6.5.1.1.task_rate_free"]
    kin = {"fairness": _rows({"obstacle_free": [0.018, 0.019, 0.020]}, metric="task_rate_hz")}
    far = {"fairness": _rows({"obstacle_free": [0.008, 0.009, 0.010]}, metric="task_rate_hz")}
    near = {"fairness": _rows({"obstacle_free": [0.017, 0.019, 0.0215]}, metric="task_rate_hz")}
    c = compare(row, far, kin, evaluate(row, far), evaluate(row, kin))
    assert c.diff == pytest.approx(-0.010) and c.differs is True and c.high < 0
    c = compare(row, near, kin, evaluate(row, near), evaluate(row, kin))
    assert c.diff == pytest.approx(0.0001666667) and c.differs is False
    order = ROW["table16.ordering"]
    k, m = (
        evaluate(order, {"fairness": _rows(TABLE16_PASS)}),
        evaluate(order, {"fairness": _rows(dict(TABLE16_PASS, all_six=[0.1, 0.1]))}),
    )
    assert compare(order, {}, {}, m, k).differs is True


def test_the_table_reads_only_registered_metrics_and_every_scale_names_every_study():
    from experiments.catalog import get_experiment

    for row in ROWS:
        for s in samples(row):
            exp = get_experiment(s.study)
            assert s.metric in {m.name for m in exp.metrics}, (row.id, s.metric)
            parts = {p.name for p in exp.parts}
            assert s.where.get("part", next(iter(parts))) in parts, (row.id, s.where)
    for scale, plan in STUDY_SCALES.items():
        assert set(plan) == set(STUDIES), scale
        for study, (study_scale, runs) in plan.items():
            assert runs >= 1 and get_experiment(study).scale(study_scale)
    assert all(r.thesis is not None for r in ROWS if isinstance(r, OrderRow))
    assert len({r.id for r in ROWS}) == len(ROWS)
    assert {type(r) for r in ROWS} == {ValueRow, RatioRow, OrderRow, CurveRow}


def test_validate_tiny_writes_the_table_with_verdicts_from_real_runs(tmp_path, capsys):
    out = tmp_path / "v"
    args = build_parser().parse_args(
        ["validate", "--scale", "tiny", "--dynamics", "kinematic", "--study", "faults",
         "--workers", "1", "--out", str(out)]
    )  # fmt: skip
    assert validate.command(args) == 0
    assert (out / "faults" / "kinematic" / "results.csv").exists()
    doc = json.loads((out / "validation.json").read_text())
    meta = doc["meta"]
    assert meta["dynamics"] == ["kinematic"]
    assert meta["studies"]["faults"]["runs"] == {"kinematic": 1}
    rows = {r["id"]: r for r in doc["rows"]}
    assert set(rows) == {r.id for r in ROWS if r.id.split(".")[0] in (
        "target_lock", "obstacle_avoidance", "motor_degradation")}  # fmt: skip
    healthy = rows["target_lock.healthy_excluded"]
    assert set(healthy) >= {"thesis", "tolerance", "tolerance_source", "kinematic"}
    k = healthy["kinematic"]
    assert k["runs"] == 1 and k["n"] == 1 and math.isfinite(k["mean"])
    assert k["verdict"] == ("PASS" if k["mean"] <= 5.0 else "FAIL")
    md = (out / "validation.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| id |"))
    assert header.split("|")[1:-1] == [
        " id ", " section ", " quantity ", " thesis ", " tolerance ", " kinematic ", " verdict "
    ]  # fmt: skip
    assert "`target_lock.healthy_excluded`" in md


def test_the_table_flags_a_mujoco_row_that_differs_and_leaves_out_rows_not_run():
    from experiments.validation_report import build_json, markdown
    from experiments.validation_run import evaluate_all

    kin = {"fairness": _rows({"obstacle_free": [0.018, 0.019, 0.020]}, metric="task_rate_hz")}
    mj = {"fairness": _rows({"obstacle_free": [0.008, 0.009, 0.010]}, metric="task_rate_hz")}
    for rows in (kin["fairness"], mj["fairness"]):
        for r in rows:
            r.update(fairness=0.02, convergence_s=700.0, min_share_of_mean=0.8)
    results = evaluate_all({"kinematic": kin, "mujoco": mj}, ["kinematic", "mujoco"])
    assert {r.row.id for r in results} == {r.id for r in ROWS if samples(r)[0].study == "fairness"}
    meta = {"scale": "small", "dynamics": ["kinematic", "mujoco"], "complete": False, "studies": {}}
    md = markdown(results, meta)
    line = next(x for x in md.splitlines() if x.startswith("| `6.5.1.1.task_rate_free`"))
    cells = [c.strip() for c in line.split("|")[1:-1]]
    assert cells[6] == "PASS" and cells[8] == "**FAIL**" and cells[-1] == "**differs**"
    assert cells[-2].startswith("-0.01 [")
    assert "Partial" in md
    doc = build_json(results, meta)
    rate = next(r for r in doc["rows"] if r["id"] == "6.5.1.1.task_rate_free")
    assert rate["mujoco"]["differs"] is True and rate["kinematic"]["n"] == 3
    assert doc["meta"]["verdicts"]["kinematic"]["PASS"] >= 1


def test_runs_per_backend_override_the_scale_and_bad_values_exit_2(tmp_path, capsys):
    assert validate.parse_runs(["10", "mujoco=2"]) == {"kinematic": 10, "mujoco": 2}
    assert validate.parse_runs(["mujoco=2", "10"]) == {"kinematic": 10, "mujoco": 10}
    assert validate.parse_runs([]) == {}
    for bad, says in (("ray=3", "'ray' is not one of"), ("kinematic=x", "whole number"),
                      ("0", "at least 1")):  # fmt: skip
        args = build_parser().parse_args(
            ["validate", "--scale", "tiny", "--runs", bad, "--out", str(tmp_path / "v")]
        )
        assert validate.command(args) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: --runs:") and says in err and "Traceback" not in err
    assert not (tmp_path / "v").exists()
