"""The benchmark workload in plain NumPy, scenario by scenario, as the seed's
MATLAB would run it: the baseline of jaxplan's speed-up (issue 6, SPEC §6).

It shares the scenario *parameters* with jaxplan (``planner.PlanParams`` of
each scenario, dispersions drawn by jaxplan, converted to NumPy arrays), not
its code: every model is written again here, in the style of a MATLAB
script: the tumble by RK4 step by step, the guidance loop with a CARE solve
(``scipy.linalg.solve_continuous_are``, MATLAB's ``lqr``) at every LQR update,
the LOS frame's rate by central differences, and issue 12's planner: the
capture state first (window candidates, DLS inverse kinematics, min-max
capture rates), NOISBPP with the same reachability test, guided sampling,
costs and capture-state refinement, minimum-acceleration segments and the
same checks on them.

Two modes for the sample clouds of NOISBPP:

- ``loop``: a Python loop over the N_S samples, each scored alone (what a
  plain MATLAB for-loop does);
- ``vector``: each cloud scored at once by NumPy over the sample axis.

Random numbers come from NumPy's generator, so individual scenarios differ
from jaxplan's; the success rate is comparable, not the bits.

    python benchmarks/numpy_ref.py --n 4 --mode vector
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.linalg import expm, solve_continuous_are

# ------------------------------------------------------------------ models


def cw_matrices(n):
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3, 0], A[3, 4], A[4, 3], A[5, 2] = 3 * n * n, 2 * n, -2 * n, -n * n
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    return A, B


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def dcm(q):
    v, s = q[:3], q[3]
    return (s * s - v @ v) * np.eye(3) - 2 * s * skew(v) + 2 * np.outer(v, v)


def xi(q):
    q1, q2, q3, q4 = q
    return np.array([[q4, -q3, q2], [q3, q4, -q1], [-q2, q1, q4], [-q1, -q2, -q3]])


def tumble(J, q0, w0, dt, steps):
    Ji = np.linalg.inv(J)

    def f(q, w):
        return 0.5 * xi(q) @ w, Ji @ np.cross(J @ w, w)

    qs, ws = [q0 / np.linalg.norm(q0)], [w0]
    q, w = qs[0], w0
    for _ in range(steps):
        k1 = f(q, w)
        k2 = f(q + 0.5 * dt * k1[0], w + 0.5 * dt * k1[1])
        k3 = f(q + 0.5 * dt * k2[0], w + 0.5 * dt * k2[1])
        k4 = f(q + dt * k3[0], w + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        q = q / np.linalg.norm(q)
        w = w + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        qs.append(q)
        ws.append(w)
    return np.array(qs), np.array(ws)


def los_frame(r):
    x = -r / max(np.linalg.norm(r), 1e-300)
    c0 = np.cos(np.deg2rad(15.0))
    s = np.clip((abs(x[2]) - c0) / (1 - c0), 0, 1)
    w = s * s * (3 - 2 * s)
    ref = (1 - w) * np.array([0.0, 0, 1]) + w * np.array([0.0, 1, 0])
    z = ref - (ref @ x) * x
    z = z / max(np.linalg.norm(z), 1e-300)
    return np.column_stack([x, np.cross(z, x), z])


def base_pose(x, eps=1e-6):
    r, v = x[:3], x[3:]
    R = los_frame(r)
    Rd = (los_frame(r + eps * v) - los_frame(r - eps * v)) / (2 * eps)
    W = Rd @ R.T
    w = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, r
    return T, np.concatenate([v, w])


def guidance(g, n_steps, steps_per_lqr):
    """Adaptive LQR/APF loop; a CARE solve at every update (as ``lqr``)."""
    A, B = cw_matrices(g["n"])
    M = np.zeros((9, 9))
    M[:6, :6], M[:6, 6:] = A, B
    E = expm(M * g["dt"])
    Ad, Bd = E[:6, :6], E[:6, 6:]
    st, c = g["station"], g["keep_out"]
    xd = np.concatenate([st, np.zeros(3)])
    u_eq = -(A @ xd)[3:]
    dhat = st / np.linalg.norm(st)
    x = np.concatenate([g["r0"], g["v0"]])
    d0 = max(np.linalg.norm(x[:3] - st), g["d_min"])
    xs, arrived, i_arr, dv = [x], False, n_steps, 0.0
    hmin = np.sum((x[:3] / c) ** 2) - 1
    for k in range(n_steps):
        if k % steps_per_lqr == 0:
            d = np.clip(np.linalg.norm(x[:3] - st), g["d_min"], d0)
            alpha = (1 + np.log(d0 / d)) / d0
            R = (1 + np.exp(-d / d0)) * d / g["u_max"] ** 2 * np.eye(3)
            try:
                P_are = solve_continuous_are(A, B, alpha * np.eye(6), R)
            except ValueError:  # scipy's QZ reordering, ill-conditioned at some d: unbalanced
                P_are = solve_continuous_are(A, B, alpha * np.eye(6), R, balanced=False)
            K = np.linalg.solve(R, B.T @ P_are)
        r = x[:3]
        h = np.sum((r / c) ** 2) - 1
        e = np.exp(-abs(h) / (2 * g["k_h"]))
        nr = np.linalg.norm(r)
        gU = g["k_p"] * (
            (r / nr - dhat) * e + (nr - r @ dhat) * e * (-np.sign(h) / (2 * g["k_h"])) * 2 * r / c**2
        )
        u = np.clip(-K @ (x - xd) + u_eq - gU, -g["u_max"], g["u_max"])
        x = Ad @ x + Bd @ u
        if not arrived:
            dv += np.abs(u).sum() * g["dt"]
        hit = np.linalg.norm(x[:3] - st) < g["tol_r"] and np.linalg.norm(x[3:]) < g["tol_v"]
        if hit and not arrived:
            arrived, i_arr = True, k + 1
        hmin = min(hmin, np.sum((x[:3] / c) ** 2) - 1)
        xs.append(x)
    return np.array(xs), arrived, i_arr, dv, hmin


# ------------------------------------------------------- arm, over samples


def fk(arm, Tb, q):
    """Frames of S configurations q (S, N): origins (S, N+1, 3), axes
    (S, N, 3), end-effector (S, 4, 4), by 4×4 products per joint."""
    S, N = q.shape
    T = np.broadcast_to(Tb @ arm["T_mount"], (S, 4, 4)).copy()
    th = q + arm["theta_offset"]
    origins, axes = [T[:, :3, 3].copy()], []
    for k in range(N):
        axes.append(T[:, :3, 2].copy())
        ct, st = np.cos(th[:, k]), np.sin(th[:, k])
        ca, sa = np.cos(arm["alpha"][k]), np.sin(arm["alpha"][k])
        A = np.zeros((S, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, arm["a"][k] * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, arm["a"][k] * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3], A[:, 3, 3] = sa, ca, arm["d"][k], 1.0
        T = T @ A
        origins.append(T[:, :3, 3].copy())
    return np.stack(origins, 1), np.stack(axes, 1), T @ arm["T_tool"]


def jac_m(o, z, p_ee):
    """Arm Jacobian columns (S, 6, N) in LVLH."""
    lin = np.cross(z, p_ee[:, None, :] - o[:, :-1])
    return np.concatenate([lin, z], axis=2).transpose(0, 2, 1)


def manip(o, z, p_ee):
    J = jac_m(o, z, p_ee)
    return np.sqrt(np.maximum(np.linalg.det(J @ J.transpose(0, 2, 1)), 0.0))


def clearances(P, Tb, pts):
    """(target, base) clearances of S point sets pts (S, N+2, 3)."""
    a, b = pts[:, :-1], pts[:, 1:]
    ab = b - a
    t = np.clip(np.sum(-a * ab, 2) / np.maximum(np.sum(ab * ab, 2), 1e-300), 0, 1)
    c_t = np.linalg.norm(a + t[..., None] * ab, axis=2).min(1) - P["body_radius"] - P["link_radius"]
    s = np.linspace(0, 1, 5)
    seg = a[:, 2:, None] + s[None, None, :, None] * ab[:, 2:, None]
    local = (seg - Tb[:3, 3]) @ Tb[:3, :3]
    ex = np.abs(local) - P["base_half"]
    d_box = np.linalg.norm(np.maximum(ex, 0), axis=3) + np.minimum(ex.max(3), 0)
    return c_t, d_box.reshape(len(pts), -1).min(1) - P["link_radius"]


def points(arm, Tb, q):
    o, z, T = fk(arm, Tb, q)
    return np.concatenate([o, T[:, None, :3, 3]], 1), o, z, T


def orient_err(Ra, Rb):
    c = np.linalg.norm((Ra - Rb).reshape(len(Ra), -1), axis=1) / (2 * np.sqrt(2))
    return 2 * np.arcsin(np.clip(c, 0, 1))


# Double-integrator segments and fixed-time reachability (issue 12; the
# formulas of jaxplan/profiles.py's docstring, written again).


def reach_max(v0, v1, T, V, A):
    vp = np.minimum(0.5 * (v0 + v1 + A * T), V)
    return vp * T - ((vp - v0) ** 2 + (vp - v1) ** 2) / (2 * A)


def least_rate(v0, y, T, V, A):
    """Least end rate w with reach_max(v0, w, T) >= y (inf if none)."""
    w_lo, w_hi = np.maximum(-V, v0 - A * T), np.minimum(V, v0 + A * T)
    w_c = np.clip(2 * V - v0 - A * T, w_lo, w_hi)
    c = v0 + A * T
    w_tent = c - np.sqrt(np.maximum(2 * c * c - 2 * v0 * v0 - 4 * A * y, 0))
    w_cap = V - np.sqrt(np.maximum(2 * A * (V * T - y) - (V - v0) ** 2, 0))
    w = np.clip(np.where(y <= reach_max(v0, w_c, T, V, A), w_tent, w_cap), w_lo, w_hi)
    w = np.where(y <= reach_max(v0, w_lo, T, V, A), w_lo, w)
    return np.where(y > reach_max(v0, w_hi, T, V, A), np.inf, w)


def rate_interval(q0, v0, x, T, qf, vf, R, V, A):
    """End rates at x reachable from (q0, v0) in T and reaching (qf, vf) in R."""
    lo = np.maximum(least_rate(v0, x - q0, T, V, A), least_rate(vf, qf - x, R, V, A))
    hi = np.minimum(-least_rate(-v0, q0 - x, T, V, A), -least_rate(-vf, x - qf, R, V, A))
    return lo, hi


def reachable(dq, v0, v1, T, V, A):
    ok = (np.abs(v0) <= V) & (np.abs(v1) <= V) & (np.abs(v1 - v0) <= A * T)
    return ok & (dq <= reach_max(v0, v1, T, V, A)) & (dq >= -reach_max(-v0, -v1, T, V, A))


def position_interval(q0, v0, T, qf, vf, R, V, A):
    lo = np.maximum(
        q0 - reach_max(-v0, -np.maximum(-V, v0 - A * T), T, V, A),
        qf - reach_max(vf, np.minimum(V, vf + A * R), R, V, A),
    )
    hi = np.minimum(
        q0 + reach_max(v0, np.minimum(V, v0 + A * T), T, V, A),
        qf + reach_max(-vf, -np.maximum(-V, vf - A * R), R, V, A),
    )
    return lo, hi


def segment(q0, v0, q1, v1, T, vcap):
    """Minimum-acceleration profile (a, v_p, t1, t3) from (q0, v0) to (q1, v1) in T."""
    dq, sig, dl = q1 - q0, v0 + v1, v1 - v0
    X = 2 * dq - T * sig
    sg = np.where(X >= 0, 1.0, -1.0)
    a_t = (np.abs(X) + np.sqrt(X * X + T * T * dl * dl)) / (T * T)
    vp_t = 0.5 * (sg * a_t * T + sig)
    vc = sg * vcap
    den = vcap * T - sg * dq
    a_c = ((vc - v0) ** 2 + (vc - v1) ** 2) / (2 * np.where(den > 0, den, 1))
    use = (np.abs(vp_t) > vcap) & (den > 0) & (np.abs(v0) <= vcap) & (np.abs(v1) <= vcap)
    a, vp = np.where(use, a_c, a_t), np.where(use, vc, vp_t)
    a_s = np.where(a > 0, a, 1)
    t1 = np.clip(np.where(a > 0, np.abs(vp - v0) / a_s, 0), 0, T)
    t3 = np.clip(np.where(a > 0, np.abs(v1 - vp) / a_s, 0), 0, T - t1)
    return a, vp, t1, t3


def evaluate(sg, q0, v0, q1, v1, T, tau):
    a, vp, t1, t3 = sg
    tau = np.clip(tau, 0, T)
    a1, a3 = np.sign(vp - v0) * a, np.sign(v1 - vp) * a
    r = T - tau
    in1 = tau < t1
    in3 = (r <= t3) & ~in1
    q_coast = q0 + v0 * t1 + 0.5 * a1 * t1 * t1 + vp * (tau - t1)
    q = np.where(
        in1, q0 + v0 * tau + 0.5 * a1 * tau * tau, np.where(in3, q1 - v1 * r + 0.5 * a3 * r * r, q_coast)
    )
    qd = np.where(in1, v0 + a1 * tau, np.where(in3, v1 - a3 * r, vp))
    return q, qd


def seg_range(sg, q0, v0, q1, v1, T):
    a, vp, t1, t3 = sg
    a1, a3 = np.sign(vp - v0) * a, np.sign(v1 - vp) * a
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(a1 != 0, -v0 / np.where(a1 != 0, a1, 1), -1)
        rb = np.where(a3 != 0, v1 / np.where(a3 != 0, a3, 1), -1)
    qa = evaluate(sg, q0, v0, q1, v1, T, np.where((ta > 0) & (ta < t1), ta, 0))[0]
    qb = evaluate(sg, q0, v0, q1, v1, T, np.where((rb > 0) & (rb < t3), T - rb, T))[0]
    return np.minimum(np.minimum(q0, q1), np.minimum(qa, qb)), np.maximum(
        np.maximum(q0, q1), np.maximum(qa, qb)
    )


def seg_peaks(sg, v0, v1):
    a, vp, t1, t3 = sg
    return np.maximum(np.maximum(np.abs(v0), np.abs(v1)), np.abs(vp)), np.where(t1 + t3 > 0, a, 0)


def capture_rates(Jm, twist, v_cap):
    """Joint rates solving J_m q̇ = twist with the least max |q̇_i| / v_cap_i."""
    U, S, Vt = np.linalg.svd(Jm)
    v = Vt[:6].T @ ((U.T @ twist) / np.maximum(S, 1e-9))
    a, b = v / v_cap, Vt[6] / v_cap
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (a[None, :] - a[:, None]) / (b[:, None] - b[None, :])
        l2 = (-a[None, :] - a[:, None]) / (b[:, None] + b[None, :])
    lam = np.concatenate([[0.0], l1.ravel(), l2.ravel()])
    lam = lam[np.isfinite(lam)]
    f = np.max(np.abs(a[None, :] + lam[:, None] * b[None, :]), axis=1)
    flat = f <= f.min() * (1 + 1e-9) + 1e-15
    return v + lam[np.argmin(np.where(flat, np.abs(lam), np.inf))] * Vt[6]


def dls(J, e, lam, w):
    Jw = J / w[None, :]
    return Jw.T @ np.linalg.solve(Jw @ J.T + lam**2 * np.eye(J.shape[0]), e)


def limit_w(q, lo, hi):
    rho = (q - 0.5 * (hi + lo)) / (0.5 * (hi - lo))
    return 1 / np.maximum(1 - rho * rho, 1e-3)


def pose_err(T, Td):
    W = Td[:3, :3] @ T[:3, :3].T
    return np.concatenate(
        [Td[:3, 3] - T[:3, 3], 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])]
    )


# ------------------------------------------------------------ one scenario


def plan(P, st, rng, mode):
    g, arm, W = P["guidance"], P["arm"], P["weights"]
    dt, n_total = g["dt"], st["n_total"]
    N = len(P["q0"])
    # The plan is built within the branch limits (a joint with a margin m > 0
    # stays on its side of 0, |q| >= m) and checked against the arm's own.
    lo_chk, hi_chk = arm["q_min"], arm["q_max"]
    m_b, q0 = P["branch_margin"], P["q0"]
    on = (m_b > 0) & (np.abs(q0) >= m_b)
    lo = np.where(on & (q0 >= 0), np.maximum(lo_chk, m_b), lo_chk)
    hi = np.where(on & (q0 < 0), np.minimum(hi_chk, -m_b), hi_chk)
    arm = dict(arm, q_min=lo, q_max=hi)
    half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
    m = int(round(P["dt_int"] / dt))
    n_int = st["n_int"]

    tq, tw = tumble(P["inertia"], P["tq0"], P["omega0"], dt, n_total)
    rg = np.array([dcm(q).T @ P["grasp_p"] for q in tq])
    if P["face_grasp"]:
        # The station faces the grasp's path over the expected capture
        # window, from a first guidance pass to the configured station.
        i_arr0 = min(guidance(g, n_total, st["steps_per_lqr"])[2], n_total)
        w_lo = i_arr0 + n_int * m + int(round(P["window"][0] / dt))
        w_hi = w_lo + int(round((P["window"][1] - P["window"][0]) / dt))
        rows = np.arange(len(rg))
        inside = (rows >= w_lo) & (rows <= w_hi)
        u = rg / np.linalg.norm(rg, axis=1, keepdims=True)
        cand = u[::10]
        score = (cand @ u[inside].T > np.cos(np.deg2rad(20.0))).sum(1)
        score = np.where(inside[::10], score, -1)
        g = dict(g, station=np.linalg.norm(g["station"]) * cand[np.argmax(score)])
    xs, arrived, i_arr, dv, hmin = guidance(g, n_total, st["steps_per_lqr"])

    def grasp(i):
        i = int(np.clip(i, 0, n_total))
        At = dcm(tq[i]).T
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = At @ P["grasp_R"], At @ P["grasp_p"]
        w = At @ tw[i]
        return T, np.concatenate([np.cross(w, T[:3, 3]), w])

    def base(i):
        return base_pose(xs[int(np.clip(i, 0, n_total))])

    T = m * dt
    V, A = P["limit_margin"] * arm["qd_max"], P["limit_margin"] * arm["qdd_max"]
    vcap = (1 + 1e-6) * V  # the segments' rate cap (jaxplan's CAP_SLACK)
    tol = (0.1 * P["tol_position"], 0.1 * P["tol_attitude"])

    # The capture IK keeps the braking distance V^2/(2A) inside the limits.
    d_brake = np.minimum(V * V / (2 * A), 0.25 * (hi - lo))
    lo_ik, hi_ik = lo + d_brake, hi - d_brake

    def ik(Tb, T_d, q_init):
        """DLS with joint clamping, the self-motion pulled toward q_init
        (faded near convergence), 0.2 rad steps; (q, converged)."""
        lo, hi = lo_ik, hi_ik
        q = q_init.copy()
        for _ in range(st["ik_iters"]):
            pts, o, z, Te = points(arm, Tb, q[None])
            e = pose_err(Te[0], T_d)
            Jm = jac_m(o, z, Te[:, :3, 3])[0]
            w = limit_w(q, lo, hi)
            dq = dls(Jm, e, P["ik_damping"], w)
            blocked = ((q >= hi - 1e-9) & (dq > 0)) | ((q <= lo + 1e-9) & (dq < 0))
            Jc = np.where(blocked[None], 0, Jm)
            dq = np.where(blocked, 0, dls(Jc, e, P["ik_damping"], w))
            d0 = np.where(blocked, 0, 0.1 * min(1.0, np.linalg.norm(e) / 0.1) * (q_init - q))
            dq = dq + d0 - dls(Jc, Jc @ d0, P["ik_damping"], np.ones(N))
            dq *= min(1, 0.2 / max(np.abs(dq).max(), 1e-300))
            q = np.clip(q + dq, lo, hi)
        pts, o, z, Te = points(arm, Tb, q[None])
        ok = np.linalg.norm(Te[0, :3, 3] - T_d[:3, 3]) < tol[0]
        return q, ok and orient_err(Te[:, :3, :3], T_d[None, :3, :3])[0] < tol[1]

    def solve_capture(i, q_init):
        """IK at guidance row i from q_init, and the capture rates."""
        Tb, xb = base(i)
        T_gr, tw_gr = grasp(i)
        q_f, ok = ik(Tb, T_gr, q_init)
        pts, o, z, Te = points(arm, Tb, q_f[None])
        Jm = jac_m(o, z, Te[:, :3, 3])[0]
        Jb = np.block([[np.eye(3), -skew(Te[0, :3, 3] - Tb[:3, 3])], [np.zeros((3, 3)), np.eye(3)]])
        qd_f = capture_rates(Jm, tw_gr - Jb @ xb, V)
        c_t, c_b = clearances(P, Tb, pts)
        return q_f, qd_f, ok, min(c_t[0], c_b[0]) > 0, manip(o, z, Te[:, :3, 3])[0]

    # 2. The capture state: the best instant of each eighth of the window,
    # each with an IK from the arm's start.
    i_lo = min(i_arr, n_total) + n_int * m + int(round(P["window"][0] / dt))
    n_win = int(round((P["window"][1] - P["window"][0]) / dt)) + 1
    dist = []
    for i in range(i_lo, i_lo + n_win):
        Tb, _ = base(i)
        T0 = Tb @ arm["T_mount"]
        dist.append(np.linalg.norm(grasp(i)[0][:3, 3] - (T0[:3, 3] + arm["d"][0] * T0[:3, 2])))
    Lw = -(-n_win // 8)
    cands = (
        [i_lo]
        if P["fixed_tf"]
        else [i_lo + a + int(np.argmin(dist[a : a + Lw])) for a in range(0, n_win, Lw)]
    )
    best = None
    for i in cands:
        q_f, qd_f, ok, clear, w = solve_capture(i, P["q0"])
        rho = np.max(np.abs(qd_f) / V)
        reach = np.all(reachable(q_f - P["q0"], np.zeros(N), qd_f, n_int * T, V, A))
        feasible = ok and rho <= 1 and reach and clear
        bad = rho + P["w_min"] / max(w, 1e-12) + (0 if feasible else 1e3) + (0 if ok else 1e4)
        bad += 0 if reach else 1e2
        if best is None or bad < best[0]:
            best = (bad, i, q_f, qd_f, ok)
    _, i_f, cq_f, cqd_f, ik_ok = best
    idx = i_f - n_int * m + m * np.arange(n_int + 1)

    n_s = st["n_samples"]
    n_g = n_s // 2
    q, qd = P["q0"].copy(), np.zeros(N)
    q_hist, qd_hist = [], []

    def config_cost(qs, Tb, T_aim, wgrow):
        pts, o, z, Te = points(arm, Tb, qs)
        e_pos = np.linalg.norm(T_aim[:3, 3] - Te[:, :3, 3], axis=1)
        e_att = orient_err(Te[:, :3, :3], T_aim[None, :3, :3])
        jl = np.sum(((qs - mid) / half) ** 8, 1)
        wq = manip(o, z, Te[:, :3, 3])
        sing = P["w_min"] / np.maximum(wq, 1e-12)
        c_t, c_b = clearances(P, Tb, pts)
        pm, om, zm, Tm = points(arm, Tb, 0.5 * (qs + q))
        cm_t, cm_b = clearances(P, Tb, pm)
        v_end = np.clip(2 * (qs - q) / T - qd, -arm["qd_max"], arm["qd_max"])
        cs_t, cs_b = clearances(P, Tb, points(arm, Tb, qs + v_end * np.abs(v_end) / (2 * arm["qdd_max"]))[0])
        c0, cm = np.minimum(c_t, c_b), np.minimum(cm_t, cm_b)
        c = np.minimum(np.minimum(c0, cm), np.minimum(cs_t, cs_b))
        wq = np.minimum(wq, manip(om, zm, Tm[:, :3, 3]))
        cost = (
            wgrow * (W["position"] * e_pos + W["orientation"] * e_att)
            + W["joint_limit"] * jl
            + W["manipulability"] * sing
            + W["clearance"] * np.exp(-c / 0.1)
            + np.where(wq < 6.0 * P["w_min"], 1e3, 0.0)
        )
        return np.where(np.minimum(c0, cm) < 0, np.inf, cost)

    def velocity_cost(vs, q_k, Jm, Jb, xb, tw_gr, wgrow, Tb):
        e_v = np.linalg.norm(Jb @ xb + vs @ Jm.T - tw_gr, axis=1)
        vl = np.sum((vs / arm["qd_max"]) ** 8, 1)
        sg = segment(q, qd, q_k, vs, T, vcap)
        s_lo, s_hi = seg_range(sg, q, qd, q_k, vs, T)
        excess = np.sum(np.maximum(lo - s_lo, 0) + np.maximum(s_hi - hi, 0), 1)
        q_mid = evaluate(sg, q, qd, q_k, vs, T, 0.5 * T)[0]
        c_t, c_b = clearances(P, Tb, points(arm, Tb, q_mid)[0])
        return (
            wgrow * W["velocity"] * e_v
            + W["velocity_limit"] * vl
            + W["acceleration"] * np.max(sg[0] / arm["qdd_max"], 1) ** 2
            + 1e3 * excess
            + W["clearance"] * np.exp(-np.minimum(c_t, c_b) / 0.1)
        )

    def score(fn, xs_, *args):
        if mode == "vector":
            return fn(xs_, *args)
        return np.array([fn(xs_[j : j + 1], *args)[0] for j in range(len(xs_))])

    def centred(shape):
        return (rng.random(shape) + rng.random(shape) - 1) * np.sqrt(6.0)

    # 3. NOISBPP, in 4 blocks; the capture state is re-solved from the
    # waypoint reached before blocks 2-4, and kept only if it is feasible
    # and reachable from there.
    L_blk = -(-(n_int - 1) // 4)
    for k in range(1, n_int):
        if k > 1 and (k - 1) % L_blk == 0:
            q_f, qd_f, ok, clear, _ = solve_capture(i_f, q)
            R_f = (n_int - (k - 1)) * T
            good = ok and clear and np.max(np.abs(qd_f) / V) <= 1
            if good and np.all(reachable(q_f - q, qd, qd_f, R_f, V, A)):
                cq_f, cqd_f, ik_ok = q_f, qd_f, True
        R = (n_int - k) * T
        wgrow = (k / n_int) ** W["growth"]
        Tb, xb = base(idx[k])
        # The aim: the grasp frame at t_k, but at most 0.5 rad of tumble
        # before t_f (and then with zero twist).
        n_lead = int(0.5 / (max(np.linalg.norm(tw[int(np.clip(idx[k], 0, n_total))]), 1e-9) * dt))
        i_aim = max(idx[k], i_f - min(n_lead, 10**6))
        T_gr, tw_gr = grasp(i_aim)
        tw_gr = tw_gr if i_aim == idx[k] else 0.0 * tw_gr
        T_aim = T_gr.copy()
        T_aim[:3, 3] -= P["standoff"] * (1 - k / n_int) * T_gr[:3, 2]
        sg_ref = segment(q, qd, cq_f, cqd_f, T + R, vcap)
        q_ref, qd_ref = evaluate(sg_ref, q, qd, cq_f, cqd_f, T + R, T)
        x_lo, x_hi = position_interval(q, qd, T, cq_f, cqd_f, R, V, A)
        margin = np.minimum(0.25 * arm["qd_max"] * T, 0.25 * half)
        r_lo, r_hi = np.maximum(x_lo + 1e-9, lo + margin), np.minimum(x_hi - 1e-9, hi - margin)
        reach = 0.25 * A * T * T
        q_lo, q_hi = np.maximum(q + qd * T - reach, r_lo), np.minimum(q + qd * T + reach, r_hi)
        miss = q_lo > q_hi
        q_lo, q_hi = np.where(miss, r_lo, q_lo), np.where(miss, r_hi, q_hi)
        q_lo, q_hi = np.minimum(q_lo, q_hi), np.maximum(q_lo, q_hi)
        qs = q_lo + (q_hi - q_lo) * rng.random((n_s, N))
        q_pred = q + qd * T
        pts, o, z, Te = points(arm, Tb, q_pred[None])
        Jm0 = jac_m(o, z, Te[:, :3, 3])[0]
        q_aim = q_pred + dls(Jm0, pose_err(Te[0], T_aim), P["ik_damping"], limit_w(q_pred, lo, hi))
        qs[:n_g] = np.clip(q_aim + (0.25 * (q_hi - q_lo) + 1e-9) * centred((n_g, N)), q_lo, q_hi)
        qs[0] = q_ref
        r_l, r_h = rate_interval(q, qd, qs, T, cq_f, cqd_f, R, V, A)
        cq = score(config_cost, qs, Tb, T_aim, wgrow)
        cq = np.where(np.isfinite(cq) & np.all(r_l <= r_h, 1), cq, np.inf)
        ref_ok = np.isfinite(cq[0]) and np.all((q_ref >= lo) & (q_ref <= hi))
        cq[0] = cq[0] if ref_ok else 1e300
        q_k = qs[np.argmin(cq)]
        v_lo, v_hi = rate_interval(q, qd, q_k, T, cq_f, cqd_f, R, V, A)
        empty = v_lo > v_hi
        v_mid = np.clip(qd_ref, np.minimum(v_lo, v_hi), np.maximum(v_lo, v_hi))
        v_lo, v_hi = np.where(empty, v_mid, v_lo), np.where(empty, v_mid, v_hi)
        s_lo = np.maximum(v_lo, -np.sqrt(2 * A * np.maximum(q_k - lo, 0)))
        s_hi = np.minimum(v_hi, np.sqrt(2 * A * np.maximum(hi - q_k, 0)))
        ok_stop = s_lo <= s_hi
        v_lo, v_hi = np.where(ok_stop, s_lo, v_lo), np.where(ok_stop, s_hi, v_hi)
        pts, o, z, Te = points(arm, Tb, q_k[None])
        Jm = jac_m(o, z, Te[:, :3, 3])[0]
        Jb = np.block([[np.eye(3), -skew(Te[0, :3, 3] - Tb[:3, 3])], [np.zeros((3, 3)), np.eye(3)]])
        vs = v_lo + (v_hi - v_lo) * rng.random((n_s, N))
        v_aim = dls(Jm, tw_gr - Jb @ xb, P["ik_damping"], limit_w(q_k, lo, hi))
        vs[:n_g] = np.clip(v_aim + (0.25 * (v_hi - v_lo) + 1e-12) * centred((n_g, N)), v_lo, v_hi)
        vs[0] = np.clip(qd_ref, v_lo, v_hi)
        cv = score(velocity_cost, vs, q_k, Jm, Jb, xb, tw_gr, wgrow, Tb)
        qd_k = vs[np.argmin(np.where(np.isfinite(cv), cv, np.inf))]
        q, qd = q_k, qd_k
        q_hist.append(q)
        qd_hist.append(qd)

    # 4. The last segment ends on the capture state; capture check by FK.
    Tb_f, xb_f = base(i_f)
    T_gr, tw_gr = grasp(i_f)
    pts, o, z, Te = points(arm, Tb_f, cq_f[None])
    Jm = jac_m(o, z, Te[:, :3, 3])[0]
    Jb = np.block([[np.eye(3), -skew(Te[0, :3, 3] - Tb_f[:3, 3])], [np.zeros((3, 3)), np.eye(3)]])
    tw_f = Jb @ xb_f + Jm @ cqd_f
    pos_err = np.linalg.norm(Te[0, :3, 3] - T_gr[:3, 3])
    att_err = orient_err(Te[:, :3, :3], T_gr[None, :3, :3])[0]

    # 5. Checks on the segments' profiles: exact peaks and range, clearance
    # and manipulability at 8 points per segment.
    q_way = np.vstack([P["q0"], *q_hist, cq_f])
    qd_way = np.vstack([np.zeros(N), *qd_hist, cqd_f])
    q0w, v0w, q1w, v1w = q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:]
    sg = segment(q0w, v0w, q1w, v1w, T, vcap)
    vpk, apk = seg_peaks(sg, v0w, v1w)
    s_lo, s_hi = seg_range(sg, q0w, v0w, q1w, v1w, T)
    s8 = np.arange(8) / 8
    fine = np.vstack(
        [
            evaluate(tuple(x[j] for x in sg), q0w[j], v0w[j], q1w[j], v1w[j], T, sj * T)[0]
            for j in range(n_int)
            for sj in s8
        ]
        + [q_way[-1:]]
    )
    i_fine = np.round(idx[0] + np.linspace(0, 1, len(fine)) * (i_f - idx[0])).astype(int)
    clear, w_min = np.inf, np.inf
    for qf, i in zip(fine, i_fine, strict=True):
        Tb, _ = base(i)
        pts, o, z, Te = points(arm, Tb, qf[None])
        c_t, c_b = clearances(P, Tb, pts)
        clear = min(clear, c_t[0], c_b[0])
        w_min = min(w_min, manip(o, z, Te[:, :3, 3])[0])
    fov = min(
        0.5 * P["fov"] - np.arcsin(min(P["target_radius"] / np.linalg.norm(x[:3]), 1.0))
        for x in xs[: i_f + 1]
    )
    peak_qd = float(np.max(vpk / arm["qd_max"]))
    peak_qdd = float(np.max(apk / arm["qdd_max"]))
    serious = (
        (not arrived)
        or hmin < 0
        or clear < 0
        or not ik_ok
        or pos_err > P["tol_position"]
        or att_err > P["tol_attitude"]
        or np.linalg.norm(tw_f[:3] - tw_gr[:3]) > P["tol_velocity"]
        or np.linalg.norm(tw_f[3:] - tw_gr[3:]) > P["tol_rate"]
        or np.any(s_lo < lo_chk - 1e-9)
        or np.any(s_hi > hi_chk + 1e-9)
        or peak_qd > 1 + 1e-9
        or peak_qdd > 1 + 1e-9
        or fov < 0
    )
    return {
        "success": not serious,
        "delta_v": dv,
        "peak_qd": peak_qd,
        "peak_qdd": peak_qdd,
        "w_min": w_min,
    }


# ------------------------------------------------------------------ driver


def _np_tree(x):
    if hasattr(x, "_asdict"):
        return {k: _np_tree(v) for k, v in x._asdict().items()}
    a = np.asarray(x)
    return a.item() if a.ndim == 0 else a


def scenario_params(camp, ids):
    """PlanParams of scenarios ``ids`` of grid point 0, as NumPy dicts, with
    the dispersions jaxplan draws for them."""
    import jax
    import jax.numpy as jnp

    from jaxplan.program import scenario_params as params_of
    from jaxplan.scenario import plan_static, scenario_values

    gp = camp.grid()[0]
    s = gp.scenario
    base = {k: jnp.asarray(v) for k, v in scenario_values(s).items()}  # no knowledge parameters

    def one(sid):
        return params_of(camp, gp, sid, base=base)[0]

    f = jax.jit(one)
    ps = [_np_tree(f(jnp.asarray(i, jnp.int32))) for i in ids]
    st = plan_static(s)
    static = {
        "n_total": st.grid.n_steps,
        "steps_per_lqr": st.grid.steps_per_lqr,
        "n_int": st.n_int,
        "n_samples": st.n_samples,
        "ik_iters": st.ik_iters,
    }
    return ps, static


def run(camp, ids, mode, seed=0):
    ps, st = scenario_params(camp, ids)
    out, ts = [], []
    for i, P in zip(ids, ps, strict=True):
        rng = np.random.default_rng([seed, int(i)])
        t0 = time.perf_counter()
        out.append(plan(P, st, rng, mode))
        ts.append(time.perf_counter() - t0)
    return out, ts


def main():
    from pathlib import Path

    import jaxplan

    jaxplan.enable_x64()
    from jaxplan.campaign import load_campaign

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--mode", choices=["loop", "vector"], default="vector")
    a = ap.parse_args()
    camp = load_campaign(Path(__file__).resolve().parents[1] / "campaigns" / "bench.yaml")
    out, ts = run(camp, range(a.n), a.mode)
    print(f"{a.mode}: {sum(o['success'] for o in out)}/{a.n} success, median {np.median(ts):.2f} s/scenario")


if __name__ == "__main__":
    main()
