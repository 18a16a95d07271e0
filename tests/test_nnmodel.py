"""The §6.4.1 neural network: Levenberg–Marquardt fit of a tansig/logsig network, and the
comm-range study's fit on 4 and 8 robots tested on 6."""

from __future__ import annotations

import numpy as np

from experiments import nnmodel
from experiments.nnmodel import fit_network, logsig, tansig
from experiments.studies.comm_range import RANGES, TASKS, nn_report


def _smooth(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + 0.5 * x[:, 1] ** 2


def _grid(n: int = 8) -> np.ndarray:
    g = np.linspace(-2.0, 2.0, n)
    return np.array([(a, b) for a in g for b in g])


def test_fit_recovers_a_known_smooth_function_between_training_points():
    x = _grid()
    net = fit_network(x, _smooth(x), np.random.default_rng(0), restarts=2)
    assert net.train_mse < 1e-4  # scaled units, the thesis trained to 0.0005
    probe = np.random.default_rng(5).uniform(-1.8, 1.8, (200, 2))
    rmse = np.sqrt(np.mean((net.predict(probe) - _smooth(probe)) ** 2))
    assert rmse < 0.02 * np.ptp(_smooth(x))


def test_fit_in_physical_units_undoes_the_input_and_output_scaling():
    x = _grid(6) * np.array([50.0, 10.0]) + np.array([75.0, 20.0])  # ranges like metres and tasks
    y = 300.0 + 40.0 * np.tanh((x[:, 0] - 75.0) / 40.0) + 3.0 * x[:, 1]
    net = fit_network(x, y, np.random.default_rng(1), restarts=2)
    assert np.max(np.abs(net.predict(x) - y)) < 0.02 * np.ptp(y)


def test_same_rng_seed_gives_the_same_network():
    x = _grid(5)
    a = fit_network(x, _smooth(x), np.random.default_rng(3), restarts=1, max_nfev=200)
    b = fit_network(x, _smooth(x), np.random.default_rng(3), restarts=1, max_nfev=200)
    assert all(np.array_equal(u, v) for u, v in zip(a.weights, b.weights, strict=True))


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    shapes = nnmodel._shapes(3, (5, 4))
    theta = rng.normal(size=sum(i * o + o for i, o in shapes))
    x = rng.uniform(-1.0, 1.0, (7, 3))
    acts = ("tansig", "logsig")

    def out(t):
        w, b = nnmodel._unpack(t, shapes)
        return nnmodel._forward(w, b, acts, x)[-1][:, 0]

    w, _ = nnmodel._unpack(theta, shapes)
    jac = nnmodel._jacobian(w, acts, nnmodel._forward(*nnmodel._unpack(theta, shapes), acts, x))
    eps = 1e-6
    numeric = np.stack(
        [(out(theta + eps * e) - out(theta - eps * e)) / (2 * eps) for e in np.eye(len(theta))],
        axis=1,
    )
    np.testing.assert_allclose(jac, numeric, atol=1e-7)


def test_activations_are_matlabs_tansig_and_logsig_without_overflow():
    z = np.array([-800.0, -1.0, 0.0, 2.0, 800.0])
    np.testing.assert_allclose(tansig(z), 2.0 / (1.0 + np.exp(-2.0 * np.clip(z, -50, 50))) - 1.0)
    np.testing.assert_allclose(logsig(z), 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50))), atol=1e-15)


def test_comm_range_model_is_fitted_on_4_and_8_robots_and_tested_on_6():
    def tar(n, t, c):  # a smooth stand-in for TAR: more tasks slower, more robots and range faster
        return 100.0 + 60.0 * t / n * (1.0 + np.exp(-c / 40.0))

    rows = [
        {"robots": n, "tasks": t, "range_m": c, "tar_s": tar(n, t, c), "status": "ok"}
        for n in (4, 6, 8)
        for t in TASKS
        for c in RANGES
    ]
    censored = {"robots": 6, "tasks": 5, "range_m": 0.0, "tar_s": float("nan"), "status": "ok"}
    rows.append(censored)
    report = nn_report(rows)
    assert report["nn.train_points"][0] == 2 * len(TASKS) * len(RANGES)
    assert report["nn.test_points"][0] == len(TASKS) * len(RANGES)
    assert report["nn.train_mse_scaled"][1] == 0.0005
    assert report["nn.train_mse_scaled"][0] < 0.0005
    # 6 robots lie between the training counts: the error is that of interpolating 1/n
    assert report["nn.test_mean_abs_pct"][0] < 12.0
    assert report["nn.test_rmse_s"][0] > report["nn.train_rmse_s"][0]


def test_comm_range_model_reports_nothing_without_training_data():
    report = nn_report([{"robots": 6, "tasks": 5, "range_m": 0.0, "tar_s": 300.0, "status": "ok"}])
    assert report["nn.test_rmse_s"][0] is None and report["nn.train_points"][0] == 0
