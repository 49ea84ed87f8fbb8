"""Named one-line mutants of the core, each run against the tests that should kill it.

    python tools/mutants.py            # every mutant: killed or survived, and a summary
    python tools/mutants.py --list     # what each one changes
    python tools/mutants.py --only NAME [NAME ...]

A mutant replaces one exact, unique piece of source (the check refuses a mutant whose text is gone or not
unique, so the list follows the code), in a copy of the working tree (git ls-files) made for the run and
first on the tests' PYTHONPATH: the tree itself, and anything running from it, never sees a mutant. A mutant is killed
when its tests fail. The unmutated tests run first: a red baseline stops the run. Exit 1 if more than
ALLOWED_SURVIVORS survive.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ALLOWED_SURVIVORS = 2
TIMEOUT_S = 600


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


E, N, S, P = "tests/estimation", "tests/navigation", "tests/sim", "tests/perception"
MUTANTS = [
    # -- estimators ---------------------------------------------------------------------------------------
    Mutant("systematic-resample-biased", "qrnav_prob/estimation/resampling.py",
           "step = cumulative[m - 1] / n", "step = cumulative[m - 1] / (n + 1)", (f"{E}/test_resampling.py",)),
    Mutant("stratified-resample-ignores-weights", "qrnav_prob/estimation/resampling.py",
           "pos = before + (j + r) / alloc[k] * mass[k]", "pos = before + (j + r) / alloc[k] * 0.0",
           (f"{E}/test_resampling.py",)),
    Mutant("cloud-free-check-counts-nothing", "qrnav_prob/kernels.py",
           "        if not raster_flat[_cell(x[i], y[i], x0, y0, inv_res, width, height)]:\n            n += 1",
           "        if not raster_flat[_cell(x[i], y[i], x0, y0, inv_res, width, height)]:\n            n += 0",
           ("tests/test_mapmodel.py",)),
    Mutant("signs-near-box-without-its-far-edge", "qrnav_prob/kernels.py",
           "lo_x, hi_x = min(lo_x, x[i]), max(hi_x, x[i])", "lo_x, hi_x = min(lo_x, x[i]), max(lo_x, x[i])",
           (f"{E}/test_models.py",)),
    Mutant("likelihood-without-floor", "qrnav_prob/estimation/likelihood.py",
           "sin_a, density, peak, self.floor(z))", "sin_a, density, peak, 0.0)", (f"{E}/test_models.py",)),
    Mutant("motion-no-translation-noise", "qrnav_prob/estimation/motion.py",
           "self.alpha3 * trans**2 + self.alpha4 * (rot1**2 + rot2**2)", "self.alpha4 * (rot1**2 + rot2**2)",
           (f"{E}/test_motion.py", f"{E}/test_particle_filter.py", f"{E}/test_grid_filter.py")),
    Mutant("put-down-history-ignores-walls", "qrnav_prob/kernels.py",
           "                weight[i] = 0.0\n", "                pass\n",
           (f"{E}/test_motion.py", f"{E}/test_particle_filter.py")),
    Mutant("belief-estimate-of-every-state", "qrnav_prob/kernels.py",
           "        inside = state < 0 or states[i] == state\n", "        inside = True\n",
           (f"{E}/test_base.py", f"{E}/test_particle_filter.py")),
    Mutant("sighting-yaw-noise-without-the-rotation", "qrnav_prob/kernels.py",
           "    grads[2, 0] = (f2 * rot[0, 1] - f0 * rot[2, 1]) / n2\n", "",
           (f"{P}/test_geometry.py",)),
    Mutant("square-pose-flip-not-taken", "qrnav_prob/kernels.py",
           "        sign = 1.0 if s == 0 else -1.0\n", "        sign = 1.0\n",
           (f"{P}/test_geometry.py",)),
    Mutant("ray-skips-jump-from-the-wall", "qrnav_prob/kernels.py",
           "0 if d <= 0 else (1 if d <= 2 else", "0 if d <= 0 else (2 if d <= 2 else",
           ("tests/test_kernels.py",)),
    Mutant("grid-no-position-blur", "qrnav_prob/estimation/grid_filter.py",
           "grid[k] = cv2.filter2D(grid[k], -1, kernel, borderType=cv2.BORDER_CONSTANT)",
           "grid[k] = grid[k]", (f"{E}/test_grid_filter.py",)),
    Mutant("grid-no-heading-blur", "qrnav_prob/estimation/grid_filter.py",
           "grid[:] = _circular_blur(grid, math.sqrt(self._var_h) / self.dtheta)", "grid[:] = grid",
           (f"{E}/test_grid_filter.py",)),
    Mutant("signs-seen-through-walls", "qrnav_prob/kernels.py",
           "    return 0 <= lx < size and 0 <= ly < size and windows[sign, ly, lx]\n", "    return True\n",
           (f"{E}/test_models.py", "tests/test_kernels.py")),
    Mutant("exp-series-one-term-wrong", "qrnav_prob/kernels.py", "    p = p * r + 1.0 / 6.0\n",
           "    p = p * r + 1.0 / 5.0\n", ("tests/test_kernels.py", f"{E}/test_models.py")),
    Mutant("terms-of-poses-out-of-sight", "qrnav_prob/kernels.py",
           "        if ok[i] and _window_sees_cell(windows, sign, ix[i], iy[i], origin_x, origin_y, size):",
           "        if ok[i]:", (f"{E}/test_models.py", "tests/test_kernels.py")),
    Mutant("box-muller-radius-halved", "qrnav_prob/kernels.py",
           "radius = math.sqrt(F32(-2.0) * _log_unit32(F32(1.0) - u[i]))",
           "radius = math.sqrt(F32(-0.5) * _log_unit32(F32(1.0) - u[i]))", ("tests/test_kernels.py",)),
    Mutant("node-radius-by-squares-loose", "qrnav_prob/kernels.py", "if d2 <= r2 * (1.0 - 1e-9):",
           "if d2 <= r2 * (1.0 + 1e-3):", ("tests/test_kernels.py",)),
    Mutant("association-radius-ignored", "qrnav_prob/estimation/base.py",
           "idx, centres, self.map.node_radius_m)", "idx, centres, 1e9)",
           (f"{E}/test_sign_association.py",)),
    Mutant("put-down-not-global", "qrnav_prob/estimation/base.py",
           "        self._go_global(self.lift_pose if self.config.kidnap_prior_mass > 0 else None)\n",
           "        pass\n", (f"{E}/test_particle_filter.py", f"{E}/test_factor_graph.py")),
    Mutant("ray-skips-past-walls", "qrnav_prob/kernels.py", "else np.uint8(d - 1)))", "else np.uint8(d + 2)))",
           ("tests/test_kernels.py",)),
    Mutant("ray-lane-restarts-wrong", "qrnav_prob/kernels.py",
           "c[j], s[j], k[j], ray[j] = math.cos(angles[following]), math.sin(angles[following]), 0, following",
           "c[j], s[j], k[j], ray[j] = math.cos(angles[following]), math.sin(angles[following]), 1, following",
           ("tests/test_kernels.py",)),
    Mutant("lidar-through-obstacles", "sim/kernels.py", "out[i] = min(out[i], max(0.0, along - math.sqrt(gap)))",
           "pass", (f"{S}/test_lidar.py",)),
    Mutant("scan-endpoints-not-turned", "qrnav_prob/kernels.py",
           "xi + c * px[j] - s * py[j], yi + s * px[j] + c * py[j]", "xi + px[j], yi + py[j]",
           (f"{E}/test_scan_model.py",)),
    Mutant("scan-fused-while-still", "qrnav_prob/estimation/base.py",
           "if self._since_scan is not None and self._since_scan[0] < cfg.min_d and self._since_scan[1] < cfg.min_a:",
           "if False:", (f"{E}/test_scan_model.py",)),
    Mutant("history-driven-back-without-wheel-bias", "qrnav_prob/estimation/motion.py",
           "scales = draw_scales(motion, n, rng)", "scales = None", (f"{E}/test_motion.py",)),
    Mutant("looked-here-always", "qrnav_prob/estimation/unseen.py",
           "return self._frames >= self.cfg.min_frames or self._since == (0.0, 0.0)", "return True",
           (f"{E}/test_unseen.py",)),
    Mutant("ess-infinite-in-json", "qrnav_prob/records.py",
           "round(float(ess), 1) if math.isfinite(ess := self.effective_sample_size) else None",
           "round(float(self.effective_sample_size), 1)", (f"{E}/test_records.py",)),
    # -- navigator, evidence, executor ----------------------------------------------------------------------
    Mutant("sure-reading-any-mass", "qrnav_prob/navigation/decisions.py",
           "    if mass[key][0] < threshold:\n", "    if mass[key][0] < 0.3:\n", (N,)),
    Mutant("sure-reading-any-command", "qrnav_prob/navigation/decisions.py",
           "        if sign.command != command:\n            continue\n", "", (N,)),
    Mutant("confident-at-half", "qrnav_prob/navigation/navigator.py",
           "return belief.probability >= self.config.confidence_threshold and not belief.global_uncertainty",
           "return belief.probability >= 0.5 and not belief.global_uncertainty", (N,)),
    Mutant("transition-at-confidence", "qrnav_prob/navigation/navigator.py",
           "return max(self.config.transition_threshold, self.config.confidence_threshold)",
           "return self.config.confidence_threshold", (f"{N}/test_navigator.py",)),
    Mutant("transition-below-confidence", "qrnav_prob/navigation/navigator.py",
           "return max(self.config.transition_threshold, self.config.confidence_threshold)",
           "return self.config.transition_threshold", (f"{N}/test_navigator.py",)),
    Mutant("at-node-anywhere-near", "qrnav_prob/navigation/navigator.py",
           "return math.hypot(belief.mean[0] - cx, belief.mean[1] - cy) <= self.map.node_radius_m",
           "return math.hypot(belief.mean[0] - cx, belief.mean[1] - cy) <= 4 * self.map.node_radius_m", (N,)),
    Mutant("remembered-command-any-node", "qrnav_prob/navigation/navigator.py",
           "t - pending[0].t <= self.config.command_memory_s and pending[1].node == belief.node",
           "t - pending[0].t <= self.config.command_memory_s", (N,)),
    Mutant("any-sign-after-a-leg", "qrnav_prob/navigation/goals.py",
           "return heading is None or model.heading_of_side(sign.side).name == heading", "return True", (N,)),
    Mutant("banned-leg-frees-the-node-here", "qrnav_prob/navigation/navigator.py",
           "self._gave_up_at = via or node", "self._gave_up_at = node", (N,)),
    Mutant("legs-end-at-the-approach-point", "qrnav_prob/navigation/goals.py",
           "if d <= read_distance_m:", "if True:", (N,)),
    Mutant("scorer-first-reading-of-the-frame", "sim/scorer.py", "return min(same)[1]", "return same[0][1]", (S,)),
    Mutant("no-look-first", "qrnav_prob/navigation/navigator.py",
           "if look_first and not looked_here:", "if False:", (N,)),
    Mutant("policy-ignores-time", "qrnav_prob/navigation/evidence.py",
           "        score = gains / seconds\n", "        score = gains + 0 * seconds\n", (N,)),
    Mutant("policy-forgets-seen-views", "qrnav_prob/navigation/evidence.py",
           "return np.where(((d < cfg.spacing_m) & (turn < cfg.spacing_rad)).any(1), 0.0, 1.0)",
           "return np.ones(len(relative))", (N,)),
    Mutant("around-any-block", "qrnav_prob/navigation/lanes.py",
           "return bool(agree[beside].mean() >= MATCH_SHARE)", "return True", (N,)),
    Mutant("around-again-after-failing", "qrnav_prob/navigation/navigator.py",
           "around, self._evidence_blocked = not self._evidence_blocked, False", "around = True", (N,)),
    Mutant("around-drive-stops-short", "qrnav_prob/navigation/executor.py",
           "if a.around and not a.explore:", "if False:", (N,)),
    Mutant("goal-tolerance-loose", "qrnav_prob/navigation/executor.py",
           "if dist < (self.cfg.goal_tolerance_m if last else self.cfg.waypoint_tolerance_m):",
           "if dist < (10 * self.cfg.goal_tolerance_m if last else self.cfg.waypoint_tolerance_m):", (N,)),
    # -- the experiments' scorer ------------------------------------------------------------------------------
    Mutant("scorer-no-wrong-transitions", "sim/scorer.py",
           "            self.wrong_transitions += not right\n", "            self.wrong_transitions += 0\n",
           (f"{S}/test_mission.py",)),
    Mutant("scorer-node-only", "sim/scorer.py",
           "return sign_outcome(self.model, believed) == sign_outcome(self.model, self.model.signs[true_sign]), "
           "right_node", "return right_node, right_node", (f"{S}/test_mission.py",)),
    Mutant("success-stop-anywhere", "sim/scorer.py",
           "return bool(right and at_end and self.wrong_transitions == 0)",
           "return bool(self.wrong_transitions == 0)", (f"{S}/test_mission.py",)),
    # -- perception, payloads, input -------------------------------------------------------------------------
    Mutant("debounce-no-repeat-window", "qrnav_prob/perception/debounce.py",
           "if text == self._published and t - self._published_at < self.cfg.repeat_window_s:", "if False:",
           (P,)),
    Mutant("debounce-no-consensus", "qrnav_prob/perception/debounce.py",
           "return payload if payload is not None and self._count >= self.frames else None", "return payload",
           (P,)),
    Mutant("payload-unicode-folds", "qrnav_prob/payload.py",
           "if not text.isascii() or any(", "if any(", (f"{P}/test_payload.py",)),
    Mutant("payload-no-separators", "qrnav_prob/payload.py",
           'word = _SEPARATORS.sub("", stripped).upper()', "word = stripped.upper()", (f"{P}/test_payload.py",)),
    Mutant("frame-size-unchecked", "qrnav_prob/ros/images.py",
           "    if width * height > max_pixels:\n", "    if False:\n", ("tests/ros/test_images.py",)),
    Mutant("map-sign-size-unbounded", "qrnav_prob/mapfile.py",
           "SIGN_SIZE_RANGE_M = (0.02, 2.0)", "SIGN_SIZE_RANGE_M = (0.0, 1e308)",
           ("tests/test_mapmodel.py", "tests/test_cli_map.py")),
    Mutant("decode-cli-exit-0", "qrnav_prob/perception/cli.py",
           "    return 2 if failed else 0\n", "    return 0\n", (f"{P}/test_decode.py",)),
    Mutant("png-any-suffix", "qrnav_prob/config.py",
           '    elif path.suffix.lower() != ".png":\n', "    elif False:\n", ("tests/test_cli_map.py",)),
    Mutant("kernel-segment-skips-its-end", "qrnav_prob/kernels.py",
           "t = 1.0 if k == samples - 1 else k * dt", "t = k * dt * 0.5", ("tests/test_kernels.py",)),
    Mutant("crop-binarised-before-it-is-needed", "qrnav_prob/perception/decode.py",
           "img = _binarise(sharp) if binarise else sharp", "img = _binarise(sharp) if binarise else "
           "(sharp, _binarise(sharp))[0]", (f"{P}/test_decode.py",)),
    Mutant("binarised-against-a-flat-mean", "qrnav_prob/perception/decode.py",
           "mean = cv2.resize(mean, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)",
           "mean = np.full_like(img, int(img.mean()))", (f"{P}/test_decode.py",)),
    Mutant("every-stage-timed", "qrnav_prob/robot/stack.py",
           "        if stage not in self.timed_stages:\n", "        if False:\n", ("tests/robot/test_stack.py",)),
]


def copy_tree(to: Path) -> Path:
    """The working tree's files (tracked and new, not ignored) copied under ``to``."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, capture_output=True,
                            text=True, check=True).stdout.splitlines()
    for name in listed:
        src = REPO / name
        if src.is_file():
            (to / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, to / name)
    return to


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOCALHOST_ONLY="1",
               ROS_DOMAIN_ID=env.get("ROS_DOMAIN_ID", "97"), PYTHONPATH=str(tree))
    return env


def _pytest(tree: Path, tests: tuple[str, ...]) -> tuple[bool, float]:
    t0 = time.monotonic()
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
                           cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=TIMEOUT_S)
        ok = r.returncode == 0
    except subprocess.TimeoutExpired:
        ok = False  # a mutant that hangs the tests is caught by them
    return ok, time.monotonic() - t0


def check(m: Mutant, tree: Path = REPO) -> str | None:
    """Why a mutant cannot be applied (its text is gone or not unique), or None."""
    text = (tree / m.path).read_text()
    n = text.count(m.old)
    if n != 1:
        return f"{m.path}: the text to replace occurs {n} times (the code moved: update the mutant)"
    try:
        compile(text.replace(m.old, m.new), m.path, "exec")
    except SyntaxError as exc:
        return f"{m.path}: the mutant does not compile ({exc.msg})"
    return None


def run(tree: Path, m: Mutant) -> tuple[bool, float]:
    """(killed, seconds): the copy's file mutated for the length of its tests, then restored."""
    path = tree / m.path
    original = path.read_text()
    try:
        path.write_text(original.replace(m.old, m.new))
        shutil.rmtree(path.parent / "__pycache__", ignore_errors=True)
        passed, seconds = _pytest(tree, m.tests)
    finally:
        path.write_text(original)
    return not passed, seconds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="print the mutants and exit")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run these mutants only")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    unknown = set(args.only or ()) - {m.name for m in MUTANTS}
    if unknown:
        print(f"mutants: unknown {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    if args.list:
        for m in chosen:
            print(f"{m.name:<36} {m.path}: {m.old.strip()[:60]!r} -> {m.new.strip()[:40]!r}")
        return 0
    problems = [p for m in chosen if (p := check(m))]
    if problems:
        print("\n".join(f"mutants: {p}" for p in problems), file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="qrnav-mutants-") as tmp:
        tree = copy_tree(Path(tmp))
        tests = tuple(sorted({t for m in chosen for t in m.tests}))
        ok, seconds = _pytest(tree, tests)
        print(f"baseline: {'green' if ok else 'RED'} ({len(tests)} test paths, {seconds:.0f} s, in {tree})",
              flush=True)
        if not ok:
            return 2
        survivors = []
        for m in chosen:
            killed, seconds = run(tree, m)
            print(f"  {'killed  ' if killed else 'SURVIVED'} {m.name:<36} {seconds:5.0f} s", flush=True)
            if not killed:
                survivors.append(m.name)
    print(f"{len(chosen) - len(survivors)} of {len(chosen)} mutants killed; survivors: "
          f"{', '.join(survivors) or 'none'}")
    return 1 if len(survivors) > ALLOWED_SURVIVORS else 0


if __name__ == "__main__":
    sys.exit(main())
