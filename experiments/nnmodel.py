"""The neural-network model of thesis §6.4.1: target reaching time from (robots, tasks,
communication range), trained by Levenberg–Marquardt.

The thesis's network (MATLAB R13, Fig 76) has 4 layers and uses tansig and logsig; the figure
is not in the text. We read it as input → tansig hidden → logsig hidden → linear output
(choice documented in docs/thesis-notes.md). Inputs and output are scaled to [−1, 1] from the
training data's ranges (MATLAB's mapminmax), so the training MSE is in the units of the
thesis's "mean square error up to 0.0005". Training is scipy's MINPACK Levenberg–Marquardt
(``least_squares(method="lm")``) on residuals (ŷ − y) with an analytic Jacobian; a small weight
decay (extra residuals √λ·θ) keeps it from over-fitting few points and keeps the problem
over-determined, as MINPACK requires. The best of several random starts is kept.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["Network", "fit_network", "tansig", "logsig"]


def tansig(z: np.ndarray) -> np.ndarray:
    """MATLAB tansig: 2 / (1 + e^(−2z)) − 1 = tanh z."""
    return np.tanh(z)


def logsig(z: np.ndarray) -> np.ndarray:
    """MATLAB logsig: 1 / (1 + e^(−z))."""
    return 0.5 * (1.0 + np.tanh(0.5 * z))  # the same, without overflow for large |z|


# activation and its derivative expressed through the activation's output a
_ACT = {
    "tansig": (tansig, lambda a: 1.0 - a * a),
    "logsig": (logsig, lambda a: a * (1.0 - a)),
}


@dataclass(frozen=True, eq=False)
class Network:
    """A trained feed-forward network: ``weights[l]`` (in, out) and ``biases[l]`` (out,) per
    layer, the hidden layers' ``activations``, a linear output, and the [−1, 1] scaling of
    inputs (``x_lo``, ``x_hi``) and output (``y_lo``, ``y_hi``). ``train_mse`` is the mean square
    error on the training data in scaled units."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    x_lo: np.ndarray
    x_hi: np.ndarray
    y_lo: float
    y_hi: float
    train_mse: float

    def predict(self, x: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Outputs (n,) in the training data's units for inputs ``x`` (n, d)."""
        z = _forward(
            self.weights,
            self.biases,
            self.activations,
            _scale(np.asarray(x, float), self.x_lo, self.x_hi),
        )[-1]
        return _unscale(z[:, 0], self.y_lo, self.y_hi)


def _scale(v: np.ndarray, lo, hi) -> np.ndarray:
    span = np.where(np.asarray(hi) - np.asarray(lo) > 0, np.asarray(hi) - np.asarray(lo), 1.0)
    return 2.0 * (v - lo) / span - 1.0


def _unscale(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    span = hi - lo if hi > lo else 1.0
    return (v + 1.0) * 0.5 * span + lo


def _forward(weights, biases, activations, x: np.ndarray) -> list[np.ndarray]:
    """Layer outputs [x, a_1, ..., a_L] (the last one linear)."""
    outs = [x]
    for layer, (w, b) in enumerate(zip(weights, biases, strict=True)):
        z = outs[-1] @ w + b
        outs.append(_ACT[activations[layer]][0](z) if layer < len(activations) else z)
    return outs


def _shapes(d: int, hidden: Sequence[int]) -> list[tuple[int, int]]:
    sizes = [d, *hidden, 1]
    return list(zip(sizes[:-1], sizes[1:], strict=True))


def _unpack(theta: np.ndarray, shapes) -> tuple[list[np.ndarray], list[np.ndarray]]:
    weights, biases, k = [], [], 0
    for i, o in shapes:
        weights.append(theta[k : k + i * o].reshape(i, o))
        k += i * o
        biases.append(theta[k : k + o])
        k += o
    return weights, biases


def _jacobian(weights, activations, outs: list[np.ndarray]) -> np.ndarray:
    """d ŷ / d θ (n, P) by back-propagation, θ packed layer by layer as (W, b)."""
    n = outs[0].shape[0]
    g = np.ones((n, 1))  # d ŷ / d z of the (linear) output layer
    blocks = []
    for layer in range(len(weights) - 1, -1, -1):
        a_in = outs[layer]
        blocks.append(
            np.concatenate([(a_in[:, :, None] * g[:, None, :]).reshape(n, -1), g], axis=1)
        )
        if layer > 0:
            g = (g @ weights[layer].T) * _ACT[activations[layer - 1]][1](outs[layer])
    return np.concatenate(blocks[::-1], axis=1)


def fit_network(
    x: np.ndarray | Sequence[Sequence[float]],
    y: np.ndarray | Sequence[float],
    rng: np.random.Generator,
    hidden: Sequence[int] = (6, 4),
    activations: Sequence[str] = ("tansig", "logsig"),
    weight_decay: float = 1e-4,
    restarts: int = 4,
    max_nfev: int = 3000,
) -> Network:
    """Fit a network to inputs ``x`` (n, d) and targets ``y`` (n,) with Levenberg–Marquardt.

    ``hidden`` sizes and their ``activations`` (tansig/logsig) give the hidden layers (§6.4.1:
    4 layers counting input and output); ``weight_decay`` λ on the scaled problem;
    ``restarts`` random initial weights drawn from ``rng`` (the best fit is kept)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float).ravel()
    if x.ndim != 2 or len(x) != len(y) or len(y) == 0:
        raise ValueError(f"expected x (n, d) and y (n,), got {x.shape} and {y.shape}")
    if len(hidden) != len(activations) or any(a not in _ACT for a in activations):
        raise ValueError(f"expected one activation of {sorted(_ACT)} per hidden layer")
    activations = tuple(activations)
    x_lo, x_hi = x.min(axis=0), x.max(axis=0)
    y_lo, y_hi = float(y.min()), float(y.max())
    xs, ys = _scale(x, x_lo, x_hi), _scale(y, y_lo, y_hi)
    shapes = _shapes(x.shape[1], hidden)
    root = np.sqrt(weight_decay)

    def residuals(theta: np.ndarray) -> np.ndarray:
        w, b = _unpack(theta, shapes)
        return np.concatenate([_forward(w, b, activations, xs)[-1][:, 0] - ys, root * theta])

    def jac(theta: np.ndarray) -> np.ndarray:
        w, b = _unpack(theta, shapes)
        data = _jacobian(w, activations, _forward(w, b, activations, xs))
        return np.vstack([data, root * np.eye(len(theta))])

    best = None
    for _ in range(max(1, restarts)):
        theta0 = np.concatenate(
            [
                np.concatenate([rng.normal(0.0, 1.0 / np.sqrt(i), i * o), rng.normal(0.0, 0.5, o)])
                for i, o in shapes
            ]
        )
        fit = least_squares(
            residuals, theta0, jac=jac, method="lm", max_nfev=max_nfev, xtol=1e-12, ftol=1e-12
        )
        if best is None or fit.cost < best.cost:
            best = fit
    w, b = _unpack(best.x, shapes)
    mse = float(np.mean((_forward(w, b, activations, xs)[-1][:, 0] - ys) ** 2))
    return Network(tuple(w), tuple(b), activations, x_lo, x_hi, y_lo, y_hi, mse)
