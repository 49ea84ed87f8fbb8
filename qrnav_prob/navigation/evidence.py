"""The active evidence policy: the look or drive that splits the belief's hypotheses fastest.

While the belief is below the navigator's threshold, every candidate action
is a relative motion of the robot (a turn and a pause to look; a turn and a
drive along a corridor, which may end in a look to either side; a drive to
the approach point of a node near the heaviest hypothesis, facing its
sign). For each of M hypotheses drawn from the belief the map says what the
camera would read on the way (the estimators' confident view: the signs it
reads almost surely, by payload, range and where on the way), and the
action's value is the expected reduction of the entropy of what the
navigator must decide (the (node, heading) state), over those outcomes and
the outcome "nothing read" (a reading missed with 1 - detect_probability),
per second it takes. Greedy, one action; the navigator asks again when it
is done, or sooner once the sightings on the way have settled
``replan_bits`` of the belief.

Cost: every path of every hypothesis is one batch of the view's gates (~100
poses per hypothesis), so a decision is a few milliseconds whatever the
particle count (``qrnav bench estimator`` reports ``policy_decision_ms_2000``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..headings import Heading
from ..mapmodel import MapModel
from ..records import Scan
from ..settings import Settings, param
from .actions import Action, DriveForward, Rotate, Wait
from .goals import reading_point
from .lanes import DriveLane

LOOK_TURNS_DEG = (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)  # 0: hold still and look
DRIVE_TURNS_DEG = (0.0, 90.0, -90.0, 180.0)
DRIVE_DISTANCES_M = (1.5, 3.0, 5.0, 8.0)
ALIGNED_APART_RAD = math.radians(10.0)  # a drive along a map heading this near a plain drive's turn adds nothing
RANGE_BIN_M = 1.0  # readings this far apart in range are told apart
WALL_MARGIN_M = 0.35  # a drive under a hypothesis stops this short of its walls (the robot's radius and more)
AROUND_S = 4.0  # the detour's cost on top of the drive


@dataclass(frozen=True)
class EvidencePolicyConfig(Settings):
    hypotheses: int = param(256, "hypotheses drawn from the belief per decision", lo=8, hi=4096)
    pause_s: float = param(1.0, "a look: hold still this long after the turn", unit="s", lo=0.0, hi=10.0)
    turn_speed_rad_s: float = param(1.5, "turn rate of a look (the reader is blind while turning fast)",
                                    unit="rad/s", lo=0.1, hi=1.9)
    drive_speed_m_s: float = param(0.3, "the drives' speed, for their cost", unit="m/s", lo=0.05, hi=0.46)
    step_m: float = param(0.75, "the camera's views along a drive, this far apart", unit="m", lo=0.2, hi=3.0)
    overhead_s: float = param(2.0, "fixed cost of any action (stopping, starting, the executor)", unit="s",
                              lo=0.0, hi=60.0)
    approach_reach_m: float = param(12.0, "approach points of nodes this near the heaviest hypothesis are "
                                          "candidates", unit="m", lo=0.0, hi=100.0)
    min_gain_bits: float = param(0.01, "below this expected gain nothing is worth doing: explore instead",
                                 lo=0.0, hi=10.0)
    view_frame_p: float = param(0.9, "the policy predicts a reading where the reader decodes a sign in this share "
                                     "of single frames (the camera profile's fitted model; 0.9: the estimators' "
                                     "confident view)", lo=0.05, hi=0.99)
    view_range_m: float = param(0.0, "the policy's view: farthest range (0: the estimators' confident view; the "
                                     "robot's config fills it in from view_frame_p and the camera profile)",
                                unit="m", lo=0.0, hi=30.0)
    view_min_range_m: float = param(0.0, "... and nearest range", unit="m", lo=0.0, hi=10.0)
    end_looks_deg: float = param(90.0, "drives may end in a look this far to each side (a drive to an intersection, "
                                      "then a look along it; 0: drives look ahead only)", unit="deg", lo=0.0,
                                 hi=180.0)
    aligned_drives: bool = param(False, "drives also along the map's headings as the heaviest hypothesis sees them "
                                       "(put down askew, the plain turns point at walls)")
    replan_bits: float = param(0.5, "while an action runs: choose again once the sightings have taken this much "
                                    "entropy off the belief since it was chosen (0: finish every action)",
                               lo=0.0, hi=20.0)


@dataclass(frozen=True)
class Candidate:
    """A relative motion: turn, drive ahead, turn again; with the pause after each turn."""

    turn: float
    drive_m: float
    final_turn: float = 0.0
    label: str = ""
    around: bool = False  # the drive passes what the lidar sees in its lane (DriveForward.around)


@dataclass
class PolicyChoice:
    """What the policy chose and why: the plan, its expected gain and cost, and how long the choice took."""

    plan: list[Action]
    candidate: Candidate | None
    gain_bits: float
    seconds: float
    entropy_bits: float
    cpu_ms: float


class EvidencePolicy:
    """Chooses the next evidence-gathering action from the belief's hypotheses (see the module docstring)."""

    def __init__(self, model: MapModel, view, detect_probability: float, config: EvidencePolicyConfig | None = None,
                 read_distance_m: float = 0.0, lane_half_width_m: float | None = None):
        """``view``: the estimators' confident view (``estimation.unseen.UnseenModel``), what the camera reads;
        ``read_distance_m``: where the navigator's legs end (``decisions.reading_point``);
        ``lane_half_width_m``: half the lane the executor's drives sweep (``Executor.lane_half_width_m``; the
        default executor's when None)."""
        self.map = model
        self.lane = DriveLane(model.free, lane_half_width_m)
        self.cfg = config or EvidencePolicyConfig()
        self.read_distance_m = read_distance_m
        self.view = view
        self.p_detect = float(detect_probability)
        payloads = sorted({s.payload for s in model.signs})
        self._payload_of_sign = np.array([payloads.index(s.payload) for s in model.signs], np.int64)
        rng = np.random.default_rng(20261215)  # fixed codes: the same belief gives the same choice
        self._codes = rng.random((len(payloads), 64)) + 0.5  # per (payload, range bin)
        self._step_codes = rng.random(256) + 0.5
        self._all_signs = np.arange(len(model.signs), dtype=np.int64)
        self._seen = np.zeros((0, 3))

    # -- the decision ----------------------------------------------------------------------------------
    def choose(self, poses: np.ndarray, weights: np.ndarray, scan: Scan | None, rng: np.random.Generator,
               fallback: list[Action], looked_here: bool = False, seen: np.ndarray | None = None,
               around: bool = True) -> PolicyChoice:
        """The best candidate for these weighted hypotheses; ``fallback`` when none is worth its time.

        ``looked_here``: the camera has read the current view already (the belief holds what it showed), so
        holding still to look is not a candidate. ``seen``: (K, 3) views already taken, relative to the robot
        (x ahead, y left, yaw): the estimators do not count a view twice, so a candidate gains nothing there.
        ``around``: drives may pass a block in their lane that is an obstacle (``DriveLane.obstacle_ahead``: the lidar
        sees a way past it, the heaviest hypothesis's map explains the rest of the scan); False after such a
        drive failed.
        """
        c0 = time.process_time()
        hyp = self._draw(poses, weights, rng)
        states = self.map.state_index(hyp[:, 0], hyp[:, 1], hyp[:, 2])
        entropy = entropy_bits(np.bincount(states + 1, minlength=self.map.n_states + 1) / len(hyp))
        self._seen = np.zeros((0, 3)) if seen is None else np.asarray(seen, float).reshape(-1, 3)
        candidates, signatures, seconds = self._evaluate(hyp, scan, looked_here, around)
        gains = np.array([entropy - self._posterior_entropy(sig, states) for sig in signatures])
        score = gains / seconds
        best = int(np.argmax(score)) if len(score) else -1
        cpu_ms = (time.process_time() - c0) * 1e3
        if best < 0 or gains[best] < self.cfg.min_gain_bits:
            return PolicyChoice(list(fallback), None, float(gains[best]) if best >= 0 else 0.0, 0.0, entropy, cpu_ms)
        c = candidates[best]
        return PolicyChoice(self._plan(c), c, float(gains[best]), float(seconds[best]), entropy, cpu_ms)

    def _plan(self, c: Candidate) -> list[Action]:
        plan: list[Action] = []
        speed, pause = self.cfg.turn_speed_rad_s, self.cfg.pause_s
        if abs(c.turn) <= 1e-3 and c.drive_m == 0.0:
            return [Wait(pause)]
        if abs(c.turn) > 1e-3 or c.drive_m == 0.0:
            plan.append(Rotate(c.turn, pause if c.drive_m == 0.0 else 0.0, speed))
        if c.drive_m > 0.0:
            plan.append(DriveForward(c.drive_m, explore=False, around=c.around))
        if abs(c.final_turn) > 1e-3:
            plan.append(Rotate(c.final_turn, pause, speed))
        return plan

    def _draw(self, poses: np.ndarray, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """M hypotheses: systematic draws from the weighted poses, or uniform free poses for a belief without."""
        m = self.cfg.hypotheses
        if len(poses) == 0:
            xy = self.map.free.sample(m, rng)
            return np.column_stack([xy, rng.uniform(-math.pi, math.pi, m)])
        w = np.asarray(weights, float)
        cum = np.cumsum(w / w.sum())
        idx = np.minimum(np.searchsorted(cum, (rng.random() + np.arange(m)) / m, side="right"), len(w) - 1)
        return np.asarray(poses, float)[idx, :3]

    # -- outcomes ------------------------------------------------------------------------------------------
    def _evaluate(self, hyp: np.ndarray, scan: Scan | None, looked_here: bool = False, around: bool = False):
        """(candidates, per candidate the (M,) outcome signatures, per candidate its expected seconds)."""
        cfg = self.cfg
        m = len(hyp)
        top = self._top_mode(hyp)
        mode = self._mode_pose(hyp[top])
        candidates, signatures, seconds = [], [], []
        turn_s = self._turn_s
        # looks: one view each, after the turn and the pause
        looks = [math.radians(d) for d in LOOK_TURNS_DEG if d != 0.0 or not looked_here]
        views = np.concatenate([_turned(hyp, a) for a in looks])
        codes = self._view_codes(views).reshape(len(looks), m)
        codes *= self._fresh(np.array([(0.0, 0.0, a) for a in looks]))[:, None]
        for a, code in zip(looks, codes, strict=True):
            candidates.append(Candidate(a, 0.0, label=f"look {math.degrees(a):+.0f} deg"))
            signatures.append(code)
            seconds.append(cfg.overhead_s + turn_s(a) + cfg.pause_s)
        # drives: a ray per turn, its distances prefixes of it
        steps = int(math.ceil(max(DRIVE_DISTANCES_M) / cfg.step_m))
        along = cfg.step_m * np.arange(1, steps + 1)
        for a in self._drive_turns(mode):
            clear = min(max(DRIVE_DISTANCES_M), self.lane.limit(scan, a))
            passable = around and clear < max(DRIVE_DISTANCES_M) and self.lane.obstacle_ahead(scan, a, mode)
            limit = max(DRIVE_DISTANCES_M) if passable else clear
            start = _turned(hyp, a)
            path, valid = self._ray(start, along, limit)
            top_reach = valid[top].mean(0)  # (S,) the heaviest hypothesis's map: the corridor goes on
            fresh = self._fresh(np.column_stack([along * math.cos(a), along * math.sin(a), np.full(steps, a)]))
            step_codes = self._view_codes(path.reshape(-1, 3)).reshape(m, steps) * valid * fresh
            start_code = self._view_codes(start) * self._fresh(np.array([[0.0, 0.0, a]]))[0]  # before the drive
            cumulative = start_code[:, None] + np.cumsum(step_codes * self._step_codes[:steps], axis=1)
            driven = valid.sum(1) * cfg.step_m
            ks = {d: min(int(round(d / cfg.step_m)), steps) for d in DRIVE_DISTANCES_M if d <= limit + 1e-9}
            ends = self._end_looks(start, path, valid, a, ks)
            for d, k in ks.items():
                past = d > clear + 1e-9
                if past and top_reach[k - 1] < 0.5:
                    continue  # the block is where the heaviest hypothesis's corridor ends: a wall, not an obstacle
                secs = (cfg.overhead_s + turn_s(a) + float(np.minimum(driven, d).mean()) / cfg.drive_speed_m_s
                        + (AROUND_S if past else 0.0))
                label = f"drive {d:.1f} m at {math.degrees(a):+.0f} deg" + (" around" if past else "")
                candidates.append(Candidate(a, d, label=label, around=past))
                signatures.append(cumulative[:, k - 1])
                seconds.append(secs)
                for f, code in ends.get(d, ()):
                    candidates.append(Candidate(a, d, f, label=f"{label}, look {math.degrees(f):+.0f} deg",
                                                around=past))
                    signatures.append(cumulative[:, k - 1] + code)
                    seconds.append(secs + turn_s(f) + cfg.pause_s)
        for c, signature, secs in self._approaches(hyp, top, mode, scan, around):
            candidates.append(c)
            signatures.append(signature)
            seconds.append(secs)
        return candidates, signatures, np.array(seconds)

    def _approaches(self, hyp: np.ndarray, top: np.ndarray, mode: tuple[float, float, float] | None,
                    scan: Scan | None, around: bool):
        """(candidate, signature, seconds) of each drive to an approach point near the heaviest hypothesis
        (``mode``: its mean pose)."""
        cfg = self.cfg
        m = len(hyp)
        turn_s = self._turn_s
        out = []
        for c in self._approach_candidates(mode):
            past = c.drive_m > self.lane.limit(scan, c.turn)
            if past and not (around and self.lane.obstacle_ahead(scan, c.turn, mode)):
                continue  # what the lidar sees says the way is not open: not from where the robot truly is
            start = _turned(hyp, c.turn)
            k = max(int(math.ceil(c.drive_m / cfg.step_m)), 1)
            path, valid = self._ray(start, np.linspace(c.drive_m / k, c.drive_m, k), c.drive_m)
            if not valid[top].all():
                continue  # a wall in the way under the hypothesis it is planned on
            ahead = np.linspace(c.drive_m / k, c.drive_m, k)
            fresh = self._fresh(np.column_stack([ahead * math.cos(c.turn), ahead * math.sin(c.turn),
                                                 np.full(k, c.turn)]))
            step_codes = self._view_codes(path.reshape(-1, 3)).reshape(m, k) * valid * fresh
            reached = valid.sum(1)
            end = path[np.arange(m), np.maximum(reached - 1, 0)]
            final = self._view_codes(_turned(end, c.final_turn)) * self._step_codes[k]
            driven = float((reached / k).mean()) * c.drive_m
            out.append((dataclasses.replace(c, around=True, label=c.label + " around") if past else c,
                        np.sum(step_codes * self._step_codes[:k], axis=1) + final,
                        cfg.overhead_s + turn_s(c.turn) + driven / cfg.drive_speed_m_s + turn_s(c.final_turn)
                        + cfg.pause_s + (AROUND_S if past else 0.0)))
        return out

    def _drive_turns(self, mode: tuple[float, float, float] | None) -> list[float]:
        """The drives' turns: 0, +-90 and 180 deg, and with ``aligned_drives`` the turns that face the map's four
        headings under the heaviest hypothesis (``mode``: its mean pose), where those differ by more than
        ALIGNED_APART_RAD: put down askew, the robot would otherwise drive diagonally into the walls."""
        turns = [math.radians(d) for d in DRIVE_TURNS_DEG]
        if not self.cfg.aligned_drives or mode is None:
            return turns
        for h in Heading:
            a = math.remainder(self.map.heading_yaw(h) - mode[2], math.tau)
            if min(abs(math.remainder(a - b, math.tau)) for b in turns) > ALIGNED_APART_RAD:
                turns.append(a)
        return turns

    def _end_looks(self, start: np.ndarray, path: np.ndarray, valid: np.ndarray, turn: float,
                   ks: dict[float, int]) -> dict:
        """Per drive distance, (final turn, (M,) codes of the look there) for the looks ``end_looks_deg`` to each
        side at the drive's end (where each hypothesis's drive ends: short of its walls), in one batch."""
        if self.cfg.end_looks_deg <= 0.0 or not ks:
            return {}
        m, steps = valid.shape
        side = math.radians(self.cfg.end_looks_deg)
        finals = (side,) if side > math.pi - 1e-6 else (side, -side)  # (180 deg: one look back)
        reached = np.minimum(valid.sum(1)[:, None], np.array(list(ks.values()))[None, :])  # (M, D) steps done
        end = np.where((reached > 0)[..., None], path[np.arange(m)[:, None], np.maximum(reached - 1, 0)],
                       start[:, None, :])  # (M, D, 3)
        views = np.concatenate([_turned(end.reshape(-1, 3), f) for f in finals])
        codes = self._view_codes(views).reshape(len(finals), m, len(ks))
        fresh = self._fresh(np.array([(d * math.cos(turn), d * math.sin(turn), turn + f) for d in ks for f in finals]))
        out: dict[float, list] = {}
        for j, d in enumerate(ks):
            for i, f in enumerate(finals):
                salt = self._step_codes[steps + 1 + len(finals) * j + i]  # (after the drive's own steps)
                out.setdefault(d, []).append((f, codes[i, :, j] * salt * fresh[len(finals) * j + i]))
        return out

    def _fresh(self, relative: np.ndarray) -> np.ndarray:
        """(K,) 1.0 for relative views (x ahead, y left, yaw) not taken yet, 0.0 for those the belief holds."""
        if not len(self._seen) or not len(relative):
            return np.ones(len(relative))
        cfg = self.view.cfg
        d = np.hypot(relative[:, None, 0] - self._seen[None, :, 0], relative[:, None, 1] - self._seen[None, :, 1])
        turn = np.abs(np.remainder(relative[:, None, 2] - self._seen[None, :, 2] + math.pi, math.tau) - math.pi)
        return np.where(((d < cfg.spacing_m) & (turn < cfg.spacing_rad)).any(1), 0.0, 1.0)

    def _top_mode(self, hyp: np.ndarray) -> np.ndarray:
        """The hypotheses in the most frequent (node, heading) state: the one approach drives are planned on."""
        states = self.map.state_index(hyp[:, 0], hyp[:, 1], hyp[:, 2])
        return states == np.bincount(states + 1).argmax() - 1

    def _turn_s(self, angle: float) -> float:
        """Seconds a turn by this angle takes."""
        return abs(angle) / self.cfg.turn_speed_rad_s

    @staticmethod
    def _mode_pose(mode: np.ndarray) -> tuple[float, float, float] | None:
        """The mean pose (x, y, yaw) of a mode's hypotheses; None for no hypotheses."""
        if len(mode) == 0:
            return None
        return mode[:, 0].mean(), mode[:, 1].mean(), math.atan2(np.sin(mode[:, 2]).mean(), np.cos(mode[:, 2]).mean())

    def _approach_candidates(self, mode: tuple[float, float, float] | None) -> list[Candidate]:
        """Drives to the approach points near a mode's mean pose, arriving with the approach's heading (its sign)."""
        if self.cfg.approach_reach_m <= 0 or mode is None:
            return []
        x, y, yaw = mode
        out = []
        for node in self.map.node_names:
            for h in (h for h in Heading if self.map.has_approach(node, h)):
                gx, gy = reading_point(self.map, node, h, self.read_distance_m)
                dist = math.hypot(gx - x, gy - y)
                if not 0.5 <= dist <= self.cfg.approach_reach_m:
                    continue
                turn = math.remainder(math.atan2(gy - y, gx - x) - yaw, math.tau)
                final = math.remainder(self.map.heading_yaw(h) - (yaw + turn), math.tau)
                out.append(Candidate(turn, dist, final, f"approach {node} heading {h.name}"))
        return out

    def _ray(self, start: np.ndarray, along: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
        """(M, S, 3) poses ahead of each start along its heading, and (M, S) whether each is reached."""
        c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
        path = np.empty((len(start), len(along), 3))
        path[..., 0] = start[:, 0:1] + along[None, :] * c[:, None]
        path[..., 1] = start[:, 1:2] + along[None, :] * s[:, None]
        path[..., 2] = start[:, 2:3]
        ahead_x = path[..., 0] + WALL_MARGIN_M * c[:, None]
        ahead_y = path[..., 1] + WALL_MARGIN_M * s[:, None]
        free = self.map.free.contains(ahead_x.ravel(), ahead_y.ravel()).reshape(path.shape[:2])
        valid = np.cumprod(free & (along[None, :] <= limit + 1e-9), axis=1).astype(bool)
        return path, valid

    def _view_codes(self, poses: np.ndarray) -> np.ndarray:
        """(N,) a number per pose naming what its view reads (0: nothing): a sum of (payload, range) codes."""
        out = np.zeros(len(poses))
        if len(poses) == 0:
            return out
        x, y, t = np.ascontiguousarray(poses.T, dtype=np.float32)
        g = self.view.view.gated_pairs(x, y, t, self._all_signs)
        if g is None:
            return out
        cfg = self.view.cfg
        keep = (g.d2 >= cfg.min_range_m**2) & (g.d2 <= cfg.range_m**2)
        if not isinstance(g.visible, float):
            keep &= g.visible
        signs = g.sign if np.ndim(g.sign) else np.full(len(g.rows), int(g.sign))
        rbin = np.minimum((np.sqrt(g.d2[keep]) / RANGE_BIN_M).astype(np.int64), self._codes.shape[1] - 1)
        code = self._codes[self._payload_of_sign[signs[keep]], rbin]
        return np.bincount(g.rows[keep], code, len(poses)).astype(float)  # (empty pairs: bincount gives ints)

    def _posterior_entropy(self, signature: np.ndarray, states: np.ndarray) -> float:
        """E over outcomes of H(state | outcome); a predicted reading is missed with 1 - detect_probability."""
        m = len(signature)
        key = np.round(signature, 9)
        outcomes, group = np.unique(key, return_inverse=True)
        seen = key != 0.0
        n_states = self.map.n_states + 1
        # joint (outcome, state) masses: a hypothesis that would read something does with p, else reads nothing
        empty = np.nonzero(outcomes == 0.0)[0]
        empty_group = int(empty[0]) if len(empty) else len(outcomes)
        joint = np.zeros((len(outcomes) + (0 if len(empty) else 1), n_states))
        np.add.at(joint, (group, states + 1), np.where(seen, self.p_detect, 1.0) / m)
        np.add.at(joint, (np.full(int(seen.sum()), empty_group), states[seen] + 1), (1.0 - self.p_detect) / m)
        p_outcome = joint.sum(1, keepdims=True)
        q = np.divide(joint, p_outcome, out=np.zeros_like(joint), where=p_outcome > 0)
        logs = np.log2(q, out=np.zeros_like(q), where=q > 0)
        return float(-(joint * logs).sum())


def _turned(poses: np.ndarray, angle: float) -> np.ndarray:
    out = np.array(poses, float, copy=True)
    out[:, 2] = np.remainder(out[:, 2] + angle + math.pi, math.tau) - math.pi
    return out


def entropy_bits(p: np.ndarray) -> float:
    """Shannon entropy of a distribution, in bits."""
    p = p[p > 0]
    return float(-(p * np.log2(p)).sum())
