"""The handsynth pipeline on a small synthetic case, from Python.

    python crates/py/examples/pipeline.py [--frames N] [--seed S]

1. the nominal 26-DoF hand (thesis Tables 2.2-2.6);
2. random joint configurations within the joint limits -> nail poses by forward kinematics
   (a batch: (N, 26) angles -> (N, 5, 4, 4) poses);
3. a check that the batch agrees with composing the joint exponentials one by one.
"""

import argparse
import time

import numpy as np

import handsynth as hs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)

    hand = hs.nominal_hand()
    print(f"model: {hand!r}")

    q = rng.uniform(hand.lower, hand.upper, size=(args.frames, hand.dof))
    t0 = time.perf_counter()
    poses = hs.fk_all(hand, q)
    dt = time.perf_counter() - t0
    print(f"forward kinematics: {q.shape} angles -> {poses.shape} poses in {dt * 1e3:.2f} ms")
    for k, name in enumerate(hand.branches):
        tip = poses[:, k, :3, 3]
        print(f"  {name:7s} nail travels {np.ptp(tip, axis=0).round(1)} mm (x, y, z range)")

    axes = [hs.Line.from_plucker(a[:3], a[3:]) for a in hand.axes]
    worst = 0.0
    for f in range(args.frames):
        for k in range(hand.n_branches):
            g = hs.DualQuat()
            for i in hand.chain_indices(k):
                g = g * hs.exp_revolute(axes[i], q[f, i])
            g = g * hand.tool(k)
            worst = max(worst, float(np.abs(g.to_matrix() - poses[f, k]).max()))
    print(f"batch FK vs. one-by-one product of exponentials: max |difference| = {worst:.2e}")


if __name__ == "__main__":
    main()
