"""The detection model of the project's reader on one camera profile, measured on rendered frames through it.

``qrnav bench perception --profile P --fit FILE`` decodes frames rendered at
the profile over a grid of distances, sign yaws and turn rates. The decode
rate per cell is the model: ``probability`` interpolates it (bilinearly in
log pixels per module and incidence, linearly in the turn rate), which
follows the reader's cliff (at 1280x720 it decodes every head-on frame at 6 m
and none at 7 m) that a smooth curve cannot. A logistic summary,
p = sigmoid(a + b log(px per module x cos incidence) + c incidence^2 + d |turn rate|),
is fitted to the same cells for ranges (``range_for``) and reports; the
measured spreads of range, bearing and sign yaw and the share of ambiguous
readings come with it. One JSON file per profile in ``profiles/data/detection``
holds the cells and the provenance (the command and seed that made it). The
simulator's analytic camera draws its readings from it: it stands for what
the rendered camera and the real reader do.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .. import kernels
from ..config import read_text_file
from ..errors import ConfigError

FEATURES = ("log(px per module x cos incidence)", "incidence^2 [rad^2]", "|turn rate| [rad/s]")
DEFAULT_CORNER_PX = 0.8  # a fit without its corner noise (written before it was measured): the shipped fits' middle


@dataclass(frozen=True)
class RateTable:
    """Measured decode rates on a grid: log px per module (ascending) x incidence (ascending) x turn rate."""

    log_ppm: np.ndarray  # (L,)
    incidence: np.ndarray  # (I,)
    speed: np.ndarray  # (S,) ascending, from 0
    rate: np.ndarray  # (S, L, I)

    @classmethod
    def from_cells(cls, cells: list[dict], min_distance_m: float = 0.0) -> RateTable | None:
        cells = [c for c in cells if c.get("condition") != "clean" and c["distance_m"] >= min_distance_m]
        if not cells:
            return None
        lp = np.unique([round(math.log(c["px_per_module"]), 9) for c in cells])
        inc = np.unique([round(c["incidence_rad"], 9) for c in cells])
        sp = np.unique([round(c["speed_rad_s"], 9) for c in cells])
        rate = np.full((len(sp), len(lp), len(inc)), np.nan)
        for c in cells:
            k = (np.searchsorted(sp, round(c["speed_rad_s"], 9)),
                 np.searchsorted(lp, round(math.log(c["px_per_module"]), 9)),
                 np.searchsorted(inc, round(c["incidence_rad"], 9)))
            rate[k] = c["decoded"] / c["frames"]
        if np.isnan(rate).any():
            return None
        return cls(lp, inc, sp, rate)

    def __call__(self, px_per_module, incidence_rad, speed_rad_s) -> np.ndarray:
        ppm, inc, sp = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float))
                                             for v in (px_per_module, incidence_rad, speed_rad_s)))
        shape = np.broadcast(np.asarray(px_per_module), np.asarray(incidence_rad), np.asarray(speed_rad_s)).shape
        return self._rates(ppm.ravel(), inc.ravel(), sp.ravel()).reshape(shape)

    def _rates(self, ppm, inc, sp) -> np.ndarray:
        return kernels.rate_table(self.log_ppm, self.incidence, self.speed, self.rate, np.ascontiguousarray(ppm),
                                  np.ascontiguousarray(inc), np.ascontiguousarray(sp))


@dataclass(frozen=True)
class DetectionModel:
    profile: str
    a: float
    b: float
    c: float
    d: float
    range_fraction: float  # 1-sigma range error / range
    bearing_rad: float  # 1-sigma bearing error
    sign_yaw_rad: float  # 1-sigma sign yaw error (of the better IPPE solution)
    ambiguous_share: float  # share of readings whose sign yaw flip is undecided
    wrong_flip_share: float  # share of the decided ones that picked the wrong flip
    fx_px: float  # focal length of the profile the fit was made for
    corner_px: float = DEFAULT_CORNER_PX  # 1-sigma pixel noise of a detected corner (68th percentile of the errors)
    source: str = ""
    provenance: dict = field(default_factory=dict, compare=False)
    table: RateTable | None = field(default=None, compare=False, repr=False)

    def probability(self, px_per_module, incidence_rad, speed_rad_s=0.0):
        """p(the reader decodes the sign in one frame): the measured rates, interpolated (the summary without)."""
        if self.table is not None:
            return self.table(px_per_module, incidence_rad, speed_rad_s)
        return self.summary_probability(px_per_module, incidence_rad, speed_rad_s)

    def summary_probability(self, px_per_module, incidence_rad, speed_rad_s=0.0):
        """The logistic summary's p (smooth; for ranges and reports)."""
        eff = np.maximum(px_per_module, 1e-3) * np.cos(np.minimum(np.abs(incidence_rad), 1.5))
        z = self.a + self.b * np.log(eff) + self.c * np.square(incidence_rad) + self.d * np.abs(speed_rad_s)
        return 1.0 / (1.0 + np.exp(-z))

    def px_per_module(self, range_m, size_m: float, modules: int):
        return self.fx_px * (size_m / modules) / np.maximum(range_m, 1e-3)

    def range_for(self, probability: float, size_m: float, modules: int) -> float:
        """The farthest range at which a sign seen head-on, the robot still, is decoded with ``probability``.

        From the measured rates where there are some (the last tested distance that reaches it, interpolated),
        else from the logistic summary.
        """
        if self.table is not None:
            rates = self.table.rate[0, :, 0]  # still, head-on, by log px per module ascending (far to near)
            ok = np.nonzero(rates >= probability)[0]
            if len(ok):
                i = ok[0]
                lp = self.table.log_ppm[i]
                if i > 0 and rates[i - 1] < probability:  # between the last failing and the first passing cell
                    t = (probability - rates[i - 1]) / (rates[i] - rates[i - 1])
                    lp = self.table.log_ppm[i - 1] + t * (self.table.log_ppm[i] - self.table.log_ppm[i - 1])
                return self.fx_px * (size_m / modules) / math.exp(lp)
            return 0.0
        logit = math.log(probability / (1 - probability))
        if self.b <= 0:
            return 0.0
        ppm = math.exp((logit - self.a) / self.b)
        return self.fx_px * (size_m / modules) / ppm

    @property
    def nearest_m(self) -> float:
        """The nearest distance the model was measured at (nearer, the code does not fit the frame)."""
        return _fitted_from({"provenance": self.provenance})

    def readable_span(self, probability: float, size_m: float, modules: int, speed_rad_s: float = 0.0,
                      incidence_rad: float = 0.0) -> tuple[float, float]:
        """(nearest, farthest) range, from nearest_m on, at which a sign seen at this incidence and turn rate
        is decoded with ``probability`` in one frame; (0, 0) where it never is."""
        r = np.geomspace(max(self.nearest_m, 0.05), 50.0, 800)
        ok = r[np.asarray(self.probability(self.px_per_module(r, size_m, modules), incidence_rad, speed_rad_s))
               >= probability]
        return (float(ok.min()), float(ok.max())) if len(ok) else (0.0, 0.0)

    def turn_rates(self) -> list[float]:
        """The turn rates the model was measured at (beyond the still one)."""
        return [float(s) for s in (self.table.speed if self.table is not None else (0.3, 1.0)) if s > 0]

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("a", "b", "c", "d", "range_fraction", "bearing_rad", "sign_yaw_rad",
                                              "ambiguous_share", "wrong_flip_share", "fx_px", "corner_px")}

    @classmethod
    def load(cls, profile_or_path: str) -> DetectionModel:
        """The fitted model of a shipped camera profile, or one from a JSON file written by the bench."""
        if profile_or_path.endswith(".json"):
            path = profile_or_path
        else:
            path = str(resources.files("qrnav_prob.profiles").joinpath("data", "detection", f"{profile_or_path}.json"))
            if not Path(path).is_file():
                raise ConfigError("detection model", f"no fitted detection model for camera profile "
                                                     f"'{profile_or_path}' (qrnav bench perception --profile "
                                                     f"{profile_or_path} --fit FILE makes one)")
        text = read_text_file(path)
        if (path, text) not in _LOADED:  # every trial's config asks for the same fit: parse each content once
            _LOADED[path, text] = cls._parse(text, path, profile_or_path)
        return _LOADED[path, text]

    @classmethod
    def _parse(cls, text: str, path: str, profile_or_path: str) -> DetectionModel:
        try:
            data = json.loads(text)
            fit = data["fit"]
            return cls(str(data.get("profile", profile_or_path)),
                       **{k: float(fit[k]) for k in ("a", "b", "c", "d", "range_fraction", "bearing_rad",
                                                     "sign_yaw_rad", "ambiguous_share", "wrong_flip_share", "fx_px")},
                       corner_px=float(fit.get("corner_px", DEFAULT_CORNER_PX)),
                       source=path, provenance=data.get("provenance", {}),
                       table=RateTable.from_cells(data.get("cells", []), _fitted_from(data)))
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(path, f"not a detection model file ({type(exc).__name__}: {exc})") from None


_LOADED: dict = {}  # (path, text) -> its DetectionModel (frozen; its table is never written)


def _fitted_from(data: dict) -> float:
    """The nearest distance the fit used (where the code fits the frame), from its provenance."""
    text = data.get("provenance", {}).get("fitted_on", "")
    try:
        return float(text.split(" from ")[1].split(" m")[0])
    except (IndexError, ValueError):
        return 0.0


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


def fit_detection(cells: list[dict]) -> tuple[float, float, float, float]:
    """(a, b, c, d) from cells with px_per_module, incidence_rad, speed_rad_s, decoded, frames."""
    x = np.array([[math.log(c["px_per_module"] * math.cos(c["incidence_rad"])), c["incidence_rad"] ** 2,
                   c["speed_rad_s"]] for c in cells])
    s = np.array([c["decoded"] for c in cells], float)
    n = np.array([c["frames"] for c in cells], float)
    a, b, c2, d = fit_logistic(x, s, n)
    return float(a), float(b), float(c2), float(d)
