"""Issue 3, must-show 3: scipy's least_squares on the same design equations as handsynth-synth.

Reads the instances written by `cargo run --release -p handsynth-synth --example peer_problems`
(problem, initial state, truth, and our solver's result on it) and solves every instance from
the same initial state with

  (a) least_squares(method='lm'): MINPACK lmdif, forward-difference Jacobian, dense QR --
      the thesis's solver;
  (b) least_squares(method='trf', jac_sparsity=...): trust-region reflective with the sparse
      Jacobian pattern (grouped finite differences, LSMR).

Residual (identical to crates/synth/src/problem.rs): per branch k and frame j >= 2,
E = T_j^-1 Q T_1 with Q = prod_{i in chain k} exp(dtheta_ji/2 S_i) (proximal first),
r = [2 l sigma vec(E.real); 2 vec(E.dual E.real*)], l = rot_scale (50 mm/rad), sigma the sign
that makes E.real.w >= 0. Rows frame-major, 6 per branch.

Parameterisation (the same as ours, in a chart fixed at the initial state): axis i has
4 parameters x = (a, b, c, d): direction s = Rot(a u_i + b v_i) s_i0, point p = p_i0 + c u_i + d v_i,
with (u_i, v_i) the orthonormal basis of the plane normal to the initial direction s_i0 (the
same basis as handsynth's Axis::tangent); then the relative angles of frames 2..m. The Plücker
constraints hold exactly (the line is (s, p x s) with |s| = 1). Our solver re-centres its chart
every step; scipy's stays at the start, which is harmless for rotations well below pi.

Recovered: every axis within 1e-6 rad in direction and 1e-6 mm in position (distance of the
fitted anchor point from the true line), as in the Rust example.

Each scipy run is capped in wall time (checked inside the residual function): --cap seconds, or
with --cap-factor F the larger of that and F times our time on the same instance (the default
strategy's time on the nominal starts, when the instance has it), so that a capped run that has not
recovered the subject shows a time ratio of at least F at a worse recovery. A capped run keeps its
best point so far and is reported as not converged, its time as ">= cap".

The nominal starts also carry `ours_solve`, `handsynth solve`'s default strategy (prior schedule,
range penalty, hops, scaled attempts) from the same initialisation; the time ratios of those rows
are against it, the others' against our plain LM.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
import scipy
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix


# ---- dual quaternions as (..., 8) arrays [w, x, y, z, eps w, eps x, eps y, eps z] -------------


# Left-multiplication matrices: qmul(a, b) = Lq(a) b, dqmul(a, b) = L(a) b with
# L(a) = [[Lq(a.real), 0], [Lq(a.dual), Lq(a.real)]]; built by one gather (index 8 = zero).
_QI = np.array([[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]])
_QS = np.array([[1, -1, -1, -1], [1, 1, -1, 1], [1, 1, 1, -1], [1, -1, 1, 1]], dtype=float)
_DI = np.full((8, 8), 8)
_DS = np.zeros((8, 8))
_DI[:4, :4] = _QI
_DI[4:, 4:] = _QI
_DI[4:, :4] = _QI + 4
_DS[:4, :4] = _QS
_DS[4:, 4:] = _QS
_DS[4:, :4] = _QS


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", a[..., _QI] * _QS, b)


def dqmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a9 = np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], axis=-1)
    return np.einsum("...ij,...j->...i", a9[..., _DI] * _DS, b)


def dq_inverse_unit(q: np.ndarray) -> np.ndarray:
    c = q.copy()
    c[..., 1:4] *= -1.0
    c[..., 5:8] *= -1.0
    return c


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product (np.cross has a large fixed overhead on small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rotate(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rodrigues: v rotated by the rotation vector w (rows)."""
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    k = np.where(th > 1e-300, w / np.maximum(th, 1e-300), 0.0)
    c, s = np.cos(th), np.sin(th)
    return v * c + cross(k, v) * s + k * np.sum(k * v, axis=-1, keepdims=True) * (1.0 - c)


def tangent_basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """handsynth's Axis::tangent: u from the axis of s's smallest |component|, v = s x u."""
    u = np.zeros_like(s)
    for i, si in enumerate(s):
        a = int(np.argmin(np.abs(si)))
        e = np.zeros(3)
        e[a] = 1.0
        ui = e - si * si[a]
        u[i] = ui / np.linalg.norm(ui)
    return u, np.cross(s, u)


class Design:
    """The design equations of one instance."""

    def __init__(self, inst: dict, start: dict):
        self.r = inst["n_joints"]
        self.m = inst["m"]
        self.ell = inst["rot_scale"]
        self.chains = [list(c) for c in inst["chains"]]
        self.t1 = np.array(inst["t1"])  # (b, 8)
        self.tj_inv = dq_inverse_unit(np.array(inst["tj"]))  # (b, m-1, 8)
        self.s0 = np.array(start["dirs"])
        self.p0 = np.array(start["points"])
        self.u, self.v = tangent_basis(self.s0)
        self.x0 = np.concatenate([np.zeros(4 * self.r), np.array(start["angles"]).ravel()])
        # The joints shared by every chain (the common chain) are a common prefix: compute
        # their product once per evaluation.
        pre = self.chains[0]
        for c in self.chains[1:]:
            n = 0
            while n < min(len(pre), len(c)) and pre[n] == c[n]:
                n += 1
            pre = pre[:n]
        self.common = pre
        self.nb = len(self.chains)
        width = max(len(c) for c in self.chains)
        self.pad = np.array([c + [self.r] * (width - len(c)) for c in self.chains])
        self.n = self.x0.size
        self.n_rows = 6 * len(self.chains) * (self.m - 1)

    def axes(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = x[: 4 * self.r].reshape(self.r, 4)
        s = rotate(self.s0, d[:, :1] * self.u + d[:, 1:2] * self.v)
        p = self.p0 + d[:, 2:3] * self.u + d[:, 3:4] * self.v
        return s, p

    def residual(self, x: np.ndarray) -> np.ndarray:
        s, p = self.axes(x)
        mom = cross(p, s)
        th = x[4 * self.r :].reshape(self.m - 1, self.r)
        sn, cs = np.sin(0.5 * th), np.cos(0.5 * th)
        f = self.m - 1
        # exp(dtheta/2 S_i) of every joint and frame, plus an identity at index r (padding).
        e = np.zeros((f, self.r + 1, 8))
        e[:, : self.r, 0] = cs
        e[:, : self.r, 1:4] = sn[:, :, None] * s[None, :, :]
        e[:, : self.r, 5:8] = sn[:, :, None] * mom[None, :, :]
        e[:, self.r, 0] = 1.0
        # The common chain once, then all branches together (chains padded with identities).
        acc = np.broadcast_to(self.tj_inv.transpose(1, 0, 2), (f, self.nb, 8))
        if self.common:
            qc = e[:, self.common[0], :]
            for i in self.common[1:]:
                qc = dqmul(qc, e[:, i, :])
            acc = dqmul(acc, qc[:, None, :])
        for c in range(len(self.common), self.pad.shape[1]):
            acc = dqmul(acc, e[:, self.pad[:, c], :])
        ee = dqmul(acc, self.t1[None, :, :])  # (f, b, 8)
        sigma = np.where(ee[..., 0] < 0.0, -1.0, 1.0)
        out = np.empty((f, self.nb, 6))
        out[..., :3] = 2.0 * self.ell * sigma[..., None] * ee[..., 1:4]
        rc = ee[..., :4] * np.array([1.0, -1.0, -1.0, -1.0])
        out[..., 3:] = 2.0 * qmul(ee[..., 4:], rc)[..., 1:]
        return out.ravel()

    def sparsity(self) -> lil_matrix:
        a = lil_matrix((self.n_rows, self.n), dtype=np.int8)
        nb = len(self.chains)
        for fr in range(self.m - 1):
            for k, chain in enumerate(self.chains):
                rows = range(6 * (fr * nb + k), 6 * (fr * nb + k) + 6)
                cols = [4 * i + c for i in chain for c in range(4)]
                cols += [4 * self.r + fr * self.r + i for i in chain]
                for row in rows:
                    a[row, cols] = 1
        return a

    def groups(self) -> int:
        """Evaluations per sparse finite-difference Jacobian (scipy's column groups)."""
        from scipy.optimize._numdiff import group_columns

        return int(group_columns(self.sparsity().tocsc()).max()) + 1

    def errors(self, x: np.ndarray, truth: dict) -> tuple[float, float]:
        s, p = self.axes(x)
        ts, tp = np.array(truth["dirs"]), np.array(truth["points"])
        ts = ts / np.linalg.norm(ts, axis=1, keepdims=True)
        cr = np.linalg.norm(np.cross(s, ts), axis=1)
        dt = np.abs(np.sum(s * ts, axis=1))
        ed = np.arctan2(cr, dt)
        ep = np.linalg.norm(np.cross(p - tp, ts), axis=1)
        return float(ed.max()), float(ep.max())


class Capped(Exception):
    pass


def run_scipy(design: Design, method: str, cap: float, max_iter: int) -> dict:
    best = {"cost": math.inf, "x": design.x0.copy(), "nfev": 0}
    t0 = time.perf_counter()

    def fun(x: np.ndarray) -> np.ndarray:
        if time.perf_counter() - t0 > cap:
            raise Capped()
        r = design.residual(x)
        best["nfev"] += 1
        c = 0.5 * float(r @ r)
        if c < best["cost"]:
            best["cost"], best["x"] = c, x.copy()
        return r

    kw: dict = dict(ftol=1e-15, xtol=1e-15, gtol=1e-15)
    if method == "lm":
        # lmdif: one evaluation per unknown per Jacobian; cap the iterations.
        kw.update(method="lm", max_nfev=max_iter * (design.n + 1))
    else:
        kw.update(method="trf", jac_sparsity=design.sparsity(), max_nfev=max_iter * 5)
    status = "converged"
    try:
        res = least_squares(fun, design.x0, **kw)
        x, cost = res.x, float(res.cost)
        status = f"status {res.status}" if res.status <= 0 else "converged"
        if res.status == 0:
            status = "max_nfev"
    except Capped:
        x, cost = best["x"], best["cost"]
        status = "capped"
    el = time.perf_counter() - t0
    # Iterations, estimated from the evaluations: each iteration is one finite-difference
    # Jacobian (n evaluations for lmdif, one per column group for the sparse trf) plus at
    # least one trial step.
    per_jac = design.n if method == "lm" else design.groups()
    iters = max(1.0, best["nfev"] / (per_jac + 1))
    return {
        "seconds": el,
        "x": x,
        "cost": cost,
        "status": status,
        "nfev": best["nfev"],
        "iterations": iters,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("problems", help="JSON written by the peer_problems example")
    ap.add_argument("--cap", type=float, default=60.0, help="wall-time cap per scipy run, s")
    ap.add_argument(
        "--cap-factor",
        type=float,
        default=0.0,
        help="cap each scipy run at the larger of --cap and this many times our time on the instance",
    )
    ap.add_argument("--max-iter", type=int, default=200, help="iteration cap per scipy run")
    ap.add_argument("--markdown", help="write the summary table here")
    ap.add_argument("--solvers", default="lm,trf")
    args = ap.parse_args()
    doc = json.load(open(args.problems))
    insts = doc["instances"]
    solvers = [x for x in args.solvers.split(",") if x]
    print(f"numpy {np.__version__}, scipy {scipy.__version__}; {len(insts)} instances", flush=True)
    rows: dict[tuple, list] = {}
    for inst in insts:
        key = (inst["problem"], inst["m"], inst["start"])
        ours = inst["ours"]
        rows.setdefault(key + ("ours",), []).append(
            {
                "seconds": ours["seconds"],
                "recovered": ours["recovered"],
                "status": ours["termination"],
                "per_iter": ours["seconds"] / max(1, ours["iterations"]),
            }
        )
        ref = ours
        if inst.get("ours_solve"):
            ref = inst["ours_solve"]
            rows.setdefault(key + ("ours_solve",), []).append(
                {
                    "seconds": ref["seconds"],
                    "recovered": ref["recovered"],
                    "status": "solve",
                    "per_iter": ref["seconds"] / max(1, ref["iterations"]),
                }
            )
        cap = max(args.cap, args.cap_factor * ref["seconds"])
        d = Design(inst, inst["init"])
        # Check the residual against the truth (zero) and our start cost.
        dt = Design(inst, inst["truth"])
        rt = dt.residual(dt.x0)
        assert float(rt @ rt) < 1e-18, f"truth residual {float(rt @ rt)}"
        if "init_cost" in inst:  # the same cost as ours at the start (0.5 sum r^2)
            r0 = d.residual(d.x0)
            c0 = 0.5 * float(r0 @ r0)
            assert abs(c0 - inst["init_cost"]) <= 1e-9 * max(1.0, c0), (c0, inst["init_cost"])
        for sv in solvers:
            r = run_scipy(d, sv, cap, args.max_iter)
            ed, ep = d.errors(r["x"], inst["truth"])
            rec = ed < 1e-6 and ep < 1e-6
            rows.setdefault(key + (sv,), []).append(
                {
                    "seconds": r["seconds"],
                    "recovered": rec,
                    "status": r["status"],
                    "per_iter": r["seconds"] / r["iterations"],
                }
            )
            print(
                f"{inst['name']:45s} {sv:4s} {r['status']:9s} nfev {r['nfev']:7d} cost {r['cost']:.2e} "
                f"dir {ed:.2e} pos {ep:.2e} rec {rec!s:5s} {r['seconds']:8.2f} s, ~{r['iterations']:.0f} it "
                f"(ours {ref['seconds']:.4f} s, rec {ref['recovered']}; cap {cap:.0f} s)",
                flush=True,
            )
    names = {
        "ours": "handsynth LM (analytic, Schur)",
        "ours_solve": "handsynth solve (default strategy)",
        "lm": "scipy `lm` (MINPACK lmdif, FD, dense QR)",
        "trf": "scipy `trf` + jac_sparsity (grouped FD, LSMR)",
    }
    lines = [
        "| solver | problem | m | start | recovered / total | median time (s) | time ratio vs ours "
        "| runs capped | median s / iteration | per-iteration ratio vs ours |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key in sorted({k[:3] for k in rows}, key=lambda k: (k[0], k[1], k[2] != "perturbed")):
        # Time ratios against the default strategy where the instances have it.
        ref = "ours_solve" if key + ("ours_solve",) in rows else "ours"
        ours_t = statistics.median(x["seconds"] for x in rows[key + (ref,)])
        ours_it = statistics.median(x["per_iter"] for x in rows[key + ("ours",)])
        for sv in ["ours", "ours_solve"] + solvers:
            rs = rows.get(key + (sv,), [])
            if not rs:
                continue
            med = statistics.median(x["seconds"] for x in rs)
            capped = sum(x["status"] == "capped" for x in rs)
            lb = ">= " if capped > len(rs) / 2 else ""
            ratio = f"{lb}{med / ours_t:.3g}"
            pit = statistics.median(x["per_iter"] for x in rs)
            lines.append(
                f"| {names[sv]} | {key[0]} | {key[1]} | {key[2]} | "
                f"{sum(x['recovered'] for x in rs)} / {len(rs)} | {lb}{med:.3g} | {ratio} | {capped} | "
                f"{pit:.3g} | {pit / ours_it:.0f} |"
            )
    table = "\n".join(lines)
    print(table)
    if args.markdown:
        with open(args.markdown, "w") as fh:
            fh.write(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
