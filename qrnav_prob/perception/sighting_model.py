"""The analytic sighting model: detection probability and noise, fitted from the real pipeline.

`qrnav bench perception --fit` renders frames, decodes them with the project's
reader and fits p(detect) = sigmoid(a + b * log(px_per_module) + c * yaw^2 + d * speed)
by logistic regression on the per-cell rates; the noise figures are the measured
error spreads. The fit and the data it came from live in
``perception/data/sighting_model.json``: the simulator's fast camera uses it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

DATA_FILE = "sighting_model.json"


@dataclass(frozen=True)
class AnalyticSightingModel:
    a: float
    b: float
    c: float
    d: float
    range_fraction: float  # 1-sigma range error / range
    bearing_rad: float  # 1-sigma bearing error
    sign_yaw_rad: float
    fx_px: float  # focal length the fit was made for
    source: str = ""

    def detection_probability(self, px_per_module, yaw_rad, speed_rad_s=0.0):
        z = self.a + self.b * np.log(np.maximum(px_per_module, 1e-3)) + self.c * np.asarray(yaw_rad) ** 2 \
            + self.d * np.abs(speed_rad_s)
        return 1.0 / (1.0 + np.exp(-z))

    def px_per_module(self, range_m, size_m: float, modules: int, fx_px: float | None = None):
        return (fx_px or self.fx_px) * (size_m / modules) / np.maximum(range_m, 1e-3)

    @classmethod
    def load(cls, path: str | Path | None = None) -> AnalyticSightingModel:
        if path is None:
            text = resources.files("qrnav_prob.perception").joinpath("data", DATA_FILE).read_text()
            src = f"qrnav_prob/perception/data/{DATA_FILE}"
        else:
            text = Path(path).read_text()
            src = str(path)
        fit = json.loads(text)["fit"]
        return cls(**{k: fit[k] for k in ("a", "b", "c", "d", "range_fraction", "bearing_rad", "sign_yaw_rad",
                                           "fx_px")}, source=src)


def fit_logistic(x: np.ndarray, successes: np.ndarray, trials: np.ndarray, iters: int = 50,
                 ridge: float = 1e-3) -> np.ndarray:
    """Binomial logistic regression by Newton's method (IRLS); x: (n, k) features without intercept."""
    X = np.column_stack([np.ones(len(x)), x])
    beta = np.zeros(X.shape[1])
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-(X @ beta)))
        grad = X.T @ (successes - trials * p) - ridge * beta
        W = trials * p * (1 - p)
        H = X.T @ (X * W[:, None]) + ridge * np.eye(X.shape[1])
        step = np.linalg.solve(H, grad)
        beta += step
        if np.max(np.abs(step)) < 1e-8:
            break
    return beta


def fit_from_cells(cells: list[dict], fx_px: float, noise: dict) -> dict:
    """cells: dicts with px_per_module, yaw_rad, speed_rad_s, decoded, frames."""
    x = np.array([[math.log(c["px_per_module"]), c["yaw_rad"] ** 2, c["speed_rad_s"]] for c in cells])
    s = np.array([c["decoded"] for c in cells], float)
    n = np.array([c["frames"] for c in cells], float)
    a, b, c2, d = fit_logistic(x, s, n)
    return {"a": float(a), "b": float(b), "c": float(c2), "d": float(d), "fx_px": fx_px, **noise}
