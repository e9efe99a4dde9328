"""The handsynth pipeline on a small synthetic case, from Python.

    python crates/py/examples/pipeline.py [--frames M] [--seed S] [--quiet]

1. a random generic subject around the nominal 26-DoF hand (lengths ±15 %, axes tilted up
   to 5° and moved up to 2 mm);
2. its system dimensions (thesis Table 5.2) and a synthetic task: exact nail poses in M
   frames (default 50; forward kinematics of a batch of random configurations);
3. synthesis: Levenberg-Marquardt from the nominal hand, with a progress callback
   (Ctrl-C stops it and keeps the best so far);
4. the recovered error: RMS nail pose error and the error of every joint axis against the
   truth. Exit status 0 when it is within the solver's tolerance (RMS nail position error
   ≤ its ``accept_rms``, every axis within 1e-6 rad and 1e-5 mm), 3 otherwise (an
   exception exits 1).
"""

import argparse
import sys
import time

import numpy as np

import handsynth as hs

AXIS_DIR_TOL = 1e-6  # rad
AXIS_POS_TOL = 1e-5  # mm


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    # 50 frames: the default strategy recovers 19 of 20 generic subjects there, about a third
    # at the minimal 27 (BENCHMARKS.md, issue 3); this seed at 30 frames is one it misses.
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    args = ap.parse_args()

    nominal = hs.nominal_hand()
    subject = hs.random_subject(nominal, seed=args.seed)
    d = hs.dims(nominal, frames=args.frames)
    print(f"model: {nominal!r}")
    print(f"dimensions: {d!r}")
    if d.min_frames is not None and args.frames < d.min_frames:
        print(f"note: {args.frames} frames is fewer than the {d.min_frames} the equations need")

    t0 = time.perf_counter()
    task = hs.generate_task(subject, poses=args.frames, seed=args.seed)
    print(f"task: {task!r} ({(time.perf_counter() - t0) * 1e3:.1f} ms)")
    q = task.truth_angles
    assert q is not None
    poses = hs.fk_all(subject, q)
    print(f"forward kinematics: {q.shape} angles -> {poses.shape} poses; "
          f"max |task - fk| = {np.abs(poses - task.poses).max():.1e}")

    def progress(p: dict) -> None:
        if not args.quiet and p["iteration"] % 100 == 0:
            print(f"  attempt {p['attempt']} run {p['run']} iteration {p['iteration']:4d} "
                  f"cost {p['cost']:.3e} lambda {p['lambda']:.1e}")

    sol = hs.solve(task, nominal, progress=progress)
    print(f"solution: {sol!r}")
    for r in sol.runs:
        print(f"  run: {r['iterations']} iterations, cost {r['initial_cost']:.3e} -> "
              f"{r['final_cost']:.3e}, {r['termination']}")
    if sol.interrupted:
        print("interrupted (Ctrl-C): the best solution so far is reported")

    names, dirs, poss = sol.axis_errors(hs.axes_at(subject, q[0]))
    worst_d, worst_p = int(np.argmax(dirs)), int(np.argmax(poss))
    print(f"initial RMS nail position error (nominal hand): {sol.initial_rms_position:.3e} mm")
    print(f"recovered error: RMS nail position {sol.rms_position:.3e} mm, "
          f"rotation {sol.rms_rotation:.3e} rad")
    print(f"recovered error: axes max direction {dirs[worst_d]:.3e} rad ({names[worst_d]}), "
          f"max position {poss[worst_p]:.3e} mm ({names[worst_p]})")
    tol = hs.solve_defaults()["accept_rms"]
    ok = sol.rms_position <= tol and dirs.max() <= AXIS_DIR_TOL and poss.max() <= AXIS_POS_TOL
    print(f"within tolerance (rms <= {tol:g} mm, axes <= {AXIS_DIR_TOL:g} rad / "
          f"{AXIS_POS_TOL:g} mm): {'yes' if ok else 'NO'}")
    return 0 if ok else 3  # 3: ran, but outside tolerance (an exception exits 1)


if __name__ == "__main__":
    sys.exit(main())
