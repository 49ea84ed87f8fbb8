"""Augmented MCL (Probabilistic Robotics Table 8.3): kidnaps nobody announced, caught by a falling likelihood.

Short- and long-term averages of the sighting likelihood (w_fast, w_slow); when w_fast falls below a share
of w_slow, a share of the particles is replaced by draws from the sensor proposal (sensor resetting).
"""

from __future__ import annotations


class AugmentedMCL:
    def __init__(self, enabled: bool, alpha_slow: float, alpha_fast: float, ratio: float):
        self.enabled, self.alpha_slow, self.alpha_fast, self.ratio = enabled, alpha_slow, alpha_fast, ratio
        self.reset()

    def reset(self) -> None:
        self.w_slow = self.w_fast = 0.0

    def observe(self, w_avg: float) -> None:
        """A sighting's mean likelihood (scale-free: divided by its peak density)."""
        if not self.enabled:
            return
        if self.w_slow == 0.0:
            self.w_slow = self.w_fast = w_avg
        else:
            self.w_slow += self.alpha_slow * (w_avg - self.w_slow)
            self.w_fast += self.alpha_fast * (w_avg - self.w_fast)

    def injection_probability(self) -> float:
        """max(0, 1 - w_fast / (ratio w_slow)), with a dead band.

        Sighting likelihoods vary with range and angle even when the robot is
        well localised; without the dead band (ratio) that noise alone keeps
        injecting particles at every sign with the same payload, and on an
        ambiguous map those twins then take mass from the true mode.
        """
        if not self.enabled or self.w_slow <= 0:
            return 0.0
        return max(0.0, 1.0 - self.w_fast / (self.ratio * self.w_slow))

    def inject(self, pf, z, idx) -> int:
        """Replace Binomial(n, p) particles of ``pf`` by sensor-proposal draws in free space; how many."""
        p = self.injection_probability()
        k = int(pf.rng.binomial(pf.n, p)) if p > 0 else 0
        if k == 0:
            return 0
        fresh = pf.sensor.sample_poses(z, idx, k, pf.rng)
        fresh = fresh[pf.map.free.contains(fresh[:, 0], fresh[:, 1])]
        if len(fresh):
            pf.rivals.reset()
            slots = pf.rng.choice(pf.n, len(fresh), replace=False)
            pf.poses[slots] = fresh
        return len(fresh)


