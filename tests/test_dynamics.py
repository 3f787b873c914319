"""The arm's dynamics on a moving base (issue 23, SPEC §2.7) against
Pinocchio: on 200 random arms (6 and 7 joints, random DH geometry, mount,
masses, centres of mass and inertias), random joint states and random base
motions, ``dynamics.inverse_dynamics`` (joint torques, the arm's wrench on
the base), ``dynamics.base_actuation`` and ``dynamics.momentum`` agree with
Pinocchio's RNEA and centroidal momentum of the same system (a free-flyer
root joint carrying the base, revolute z joints placed by the DH
transforms) to 1e-9 relative. jaxplan's functions run batched (``vmap``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from jaxplan import dynamics
from jaxplan.kinematics import Arm

jax.config.update("jax_enable_x64", True)

N_CASES = 100  # per joint count


def _dh(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def _inertia(rng, mass, size):
    """A physical inertia about the centre of mass: that of random point
    masses (positive definite, the triangle inequality holds)."""
    r = rng.uniform(-size, size, (6, 3))
    r -= r.mean(axis=0)
    w = np.full(6, mass / 6)
    return sum(wk * (rk @ rk * np.eye(3) - np.outer(rk, rk)) for wk, rk in zip(w, r, strict=True))


def _case(rng, n):
    T_mount = np.eye(4)
    T_mount[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T_mount[:3, 3] = rng.uniform(-1.5, 1.5, 3)
    masses = rng.uniform(1.0, 30.0, n)
    arm = dict(
        d=rng.uniform(-0.8, 0.8, n),
        a=rng.uniform(-1.2, 1.2, n),
        alpha=rng.uniform(-np.pi, np.pi, n),
        theta_offset=rng.uniform(-np.pi, np.pi, n),
        T_mount=T_mount,
        link_mass=masses,
        link_com=rng.uniform(-0.6, 0.6, (n, 3)),
        link_inertia=np.stack([_inertia(rng, m, 0.5) for m in masses]),
    )
    base = dict(mass=rng.uniform(200.0, 2000.0), inertia=_inertia(rng, 800.0, 1.2))
    state = dict(
        q=rng.uniform(-np.pi, np.pi, n),
        qd=rng.uniform(-0.5, 0.5, n),
        qdd=rng.uniform(-0.5, 0.5, n),
        twist=np.concatenate([rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.1, 0.1, 3)]),
        accel=np.concatenate([rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.05, 0.05, 3)]),
    )
    return arm, base, state


def _pinocchio_model(arm, base):
    """The system in Pinocchio: a free-flyer root joint carrying the base,
    revolute z joints placed by the DH transforms; the model and the
    joints' ids."""
    n = len(arm["d"])
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    jb = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jb, pin.Inertia(base["mass"], np.zeros(3), base["inertia"]), pin.SE3.Identity())
    parent, placement = jb, pin.SE3(arm["T_mount"][:3, :3], arm["T_mount"][:3, 3])
    joints = []
    for i in range(n):
        # Joint i's frame is DH frame i−1 turned by q_i about its z; DH frame
        # i is that frame times S_i = Rz(offset)·Tz(d)·Tx(a)·Rx(alpha).
        ji = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        S = _dh(arm["theta_offset"][i], arm["d"][i], arm["a"][i], arm["alpha"][i])
        Rs = S[:3, :3]
        inertia = pin.Inertia(
            arm["link_mass"][i], Rs @ arm["link_com"][i] + S[:3, 3], Rs @ arm["link_inertia"][i] @ Rs.T
        )
        model.appendBodyToJoint(ji, inertia, pin.SE3.Identity())
        parent, placement = ji, pin.SE3(Rs, S[:3, 3])
        joints.append(ji)
    return model, joints


def _pinocchio(arm, base, st):
    """Pinocchio's RNEA, transmitted wrench at joint 1 and centroidal momentum."""
    model, joints = _pinocchio_model(arm, base)
    data = model.createData()
    # The base at the origin with identity attitude: local = base axes.
    q = np.concatenate([np.zeros(3), [0, 0, 0, 1], st["q"]])
    v_lin, w = st["twist"][:3], st["twist"][3:]
    v = np.concatenate([st["twist"], st["qd"]])
    # Pinocchio's free-flyer acceleration is spatial: a_classical − ω × v.
    a = np.concatenate([st["accel"][:3] - np.cross(w, v_lin), st["accel"][3:], st["qdd"]])
    tau = pin.rnea(model, data, q, v, a).copy()
    f1 = pin.Force(data.f[joints[0]])  # through joint 1, its local frame (rnea fills data.f)
    pin.forwardKinematics(model, data, q)  # rnea leaves data.oMi unset
    R1 = data.oMi[joints[0]].rotation.copy()
    wrench_on_base = -np.concatenate([R1 @ f1.linear, R1 @ f1.angular])  # about joint 1's origin, o_0
    pin.computeCentroidalMomentum(model, data, q, v)
    return dict(
        tau=tau[6:],
        actuation=tau[:6],
        wrench=wrench_on_base,
        P=np.array(data.hg.linear),
        L=np.array(data.hg.angular),
        com=np.array(data.com[0]),
    )


def _stack(dicts):
    return {k: np.stack([d[k] for d in dicts]) for k in dicts[0]}


def _close(got, ref, what):
    scale = np.maximum(np.max(np.abs(ref), axis=-1, keepdims=True), 1.0)
    err = np.max(np.abs(got - ref) / scale)
    assert err < 1e-9, (what, err)
    return err


@pytest.mark.parametrize("n", [7, 6])
def test_inverse_dynamics_base_wrench_and_momentum_match_pinocchio(n):
    rng = np.random.default_rng(2300 + n)
    cases = [_case(rng, n) for _ in range(N_CASES)]
    ref = _stack([_pinocchio(*c) for c in cases])
    arms = _stack([c[0] for c in cases])
    eye = np.broadcast_to(np.eye(4), (N_CASES, 4, 4))
    zeros = np.zeros((N_CASES, n))
    arm = Arm(
        d=arms["d"],
        a=arms["a"],
        alpha=arms["alpha"],
        theta_offset=arms["theta_offset"],
        T_mount=arms["T_mount"],
        T_tool=eye,
        q_min=zeros - 10,
        q_max=zeros + 10,
        qd_max=zeros + 1,
        qdd_max=zeros + 1,
        link_mass=arms["link_mass"],
        link_com=arms["link_com"],
        link_inertia=arms["link_inertia"],
    )
    arm = jax.tree_util.tree_map(jnp.asarray, arm)
    bases = _stack([c[1] for c in cases])
    sts = _stack([c[2] for c in cases])
    tau, wrench = jax.vmap(dynamics.inverse_dynamics)(
        arm, sts["q"], sts["qd"], sts["qdd"], sts["twist"], sts["accel"]
    )
    act = jax.vmap(dynamics.base_actuation)(
        arm, bases["mass"], bases["inertia"], sts["q"], sts["qd"], sts["qdd"], sts["twist"], sts["accel"]
    )
    P, L, com = jax.vmap(dynamics.momentum)(
        arm, bases["mass"], bases["inertia"], sts["q"], sts["qd"], sts["twist"]
    )
    _close(np.asarray(tau), ref["tau"], "tau")
    _close(np.asarray(wrench), ref["wrench"], "wrench on the base")
    _close(np.asarray(act), ref["actuation"], "base actuation")
    _close(np.asarray(P), ref["P"], "linear momentum")
    _close(np.asarray(L), ref["L"], "angular momentum about the centre of mass")
    _close(np.asarray(com), ref["com"], "centre of mass")
    # The comparison is not vacuous: the torques and the wrenches are of order 1-100.
    assert np.median(np.abs(ref["tau"])) > 0.1 and np.median(np.abs(ref["wrench"])) > 0.1


def test_torques_of_a_joint_trajectory_match_lagrange_and_the_momentum_by_finite_differences():
    """Along a joint trajectory of the planner's profiles (``joint_state``
    between waypoints, its θ̈ exact), on the default arm's geometry with a
    base held still: the torques from the joint state's θ̈ equal
    d/dt ∂T/∂θ̇ − ∂T/∂θ (Lagrange, the kinetic energy differentiated by
    central differences in θ̇, θ and t), and the arm's wrench on the base
    equals −d/dt of the arm's linear momentum and of its angular momentum
    about the base origin (central differences in t). Points whose ±h
    straddle a switch of θ̈ (where the profile's θ̈ jumps) are skipped."""
    from jaxplan.planner import joint_state
    from jaxplan.scenario import default_scenario, make_arm

    rng = np.random.default_rng(23)
    base_arm = make_arm(default_scenario())
    n = base_arm.n_joints
    masses = rng.uniform(20.0, 80.0, n)
    arm = base_arm._replace(
        link_mass=jnp.asarray(masses),
        link_com=jnp.asarray(rng.uniform(-0.9, 0.9, (n, 3))),
        link_inertia=jnp.asarray(np.stack([_inertia(rng, m, 0.9) for m in masses])),
    )
    K = 6
    q_way = np.asarray(base_arm.q_min * 0) + np.cumsum(rng.uniform(-0.3, 0.3, (K + 1, n)), axis=0)
    qd_way = rng.uniform(-0.04, 0.04, (K + 1, n))
    qd_way[0] = 0.0
    traj = {
        "t_way": jnp.arange(K + 1) * 5.0,
        "q_way": jnp.asarray(q_way),
        "qd_way": jnp.asarray(qd_way),
        "qd_cap": jnp.full(n, 0.12),
    }
    ts = np.linspace(0.3, 5.0 * K - 0.3, 120)
    h_t, h = 1e-3, 1e-6
    zero = jnp.zeros((), jnp.float64)
    Z3 = jnp.zeros((3, 3))
    E = jnp.eye(n) * h

    def T(q, qd):
        return dynamics.kinetic_energy(arm, zero, Z3, q, qd)

    def dT_dq(q, qd):  # central differences, per joint
        return jax.vmap(lambda e: (T(q + e, qd) - T(q - e, qd)) / (2 * h))(E)

    def dT_dqd(q, qd):
        return jax.vmap(lambda e: (T(q, qd + e) - T(q, qd - e)) / (2 * h))(E)

    def arm_momentum(q, qd):  # linear, and angular about the base origin
        P, L, c = dynamics.momentum(arm, zero, Z3, q, qd)
        return jnp.concatenate([P, L + jnp.cross(c, P)])

    @jax.jit
    def both(t):
        (q_m, qd_m, qdd_m), (q, qd, qdd), (q_p, qd_p, qdd_p) = (
            joint_state(traj, x) for x in (t - h_t, t, t + h_t)
        )
        smooth = jnp.all(jnp.isclose(qdd_m, qdd) & jnp.isclose(qdd_p, qdd), axis=-1)
        tau, wrench = jax.vmap(lambda a, b, c: dynamics.inverse_dynamics(arm, a, b, c))(q, qd, qdd)
        lagrange = (jax.vmap(dT_dqd)(q_p, qd_p) - jax.vmap(dT_dqd)(q_m, qd_m)) / (2 * h_t) - jax.vmap(dT_dq)(
            q, qd
        )
        rate = (jax.vmap(arm_momentum)(q_p, qd_p) - jax.vmap(arm_momentum)(q_m, qd_m)) / (2 * h_t)
        o0 = arm.T_mount[:3, 3]
        wr_origin = jnp.concatenate(
            [wrench[:, :3], wrench[:, 3:] + jnp.cross(o0[None], wrench[:, :3])], axis=1
        )
        return smooth, tau, lagrange, wr_origin, rate

    smooth, tau, lagrange, wr_origin, rate = (np.asarray(x) for x in both(jnp.asarray(ts)))
    s_tau = np.maximum(np.max(np.abs(tau), axis=1), 1.0)
    s_rate = np.maximum(np.max(np.abs(rate), axis=1), 1.0)
    worst_tau = np.max((np.max(np.abs(lagrange - tau), axis=1) / s_tau)[smooth])
    worst_wr = np.max((np.max(np.abs(wr_origin + rate), axis=1) / s_rate)[smooth])
    assert smooth.sum() >= 60, smooth.sum()
    assert np.median(np.abs(tau[smooth])) > 0.1  # not vacuous: torques of order 1-100 N m
    assert worst_tau < 1e-5 and worst_wr < 1e-6, (worst_tau, worst_wr)


def test_free_floating_capture_rates_meet_the_grasp_twist_on_the_base_pinocchio_recoils():
    """The free-floating capture rates (``planner.capture.floating_capture_system``,
    the generalised Jacobian, with the momentum ``planner.floating.kept_momentum``
    of t_start): on random arms, base states at t_start (the arm at rest at
    q0, the base's pose and twist) and base poses at t_f, the momentum is
    Pinocchio's centroidal momentum (CCRBA, world frame) of the t_start
    state, and the rates solved for a random grasp twist at a new
    configuration q_f give that twist at the end-effector when the base
    moves as Pinocchio says it must: the base velocity that keeps that
    momentum at (q_f, θ̇). And the base's recoil matters: with the base's
    t_start twist kept instead, the same rates miss the grasp twist."""
    from types import SimpleNamespace

    from jaxplan import kinematics
    from jaxplan.planner.capture import floating_capture_system
    from jaxplan.planner.floating import kept_momentum

    rng = np.random.default_rng(2323)
    worst, worst_h, recoil = 0.0, 0.0, []
    for _ in range(20):
        arm_d, base, st = _case(rng, 7)
        model, _ = _pinocchio_model(arm_d, base)
        data = model.createData()

        def pose(rng):
            R = Rotation.random(random_state=rng).as_matrix()  # base -> world (LVLH)
            pos = rng.uniform(-5.0, 5.0, 3)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, pos
            return T, np.concatenate([pos, Rotation.from_matrix(R).as_quat()])  # x, y, z, w: Pinocchio's

        q0, xi0 = st["q"], st["twist"]  # xi: base axes; the arm at rest
        T0, pq0 = pose(rng)
        h = pin.computeCentroidalMomentum(
            model, data, np.concatenate([pq0, q0]), np.concatenate([xi0, np.zeros(7)])
        )
        h = np.concatenate([h.linear, h.angular])  # world axes, about the centre of mass
        q_f = q0 + rng.uniform(-0.3, 0.3, 7)
        Tf, pqf = pose(rng)  # the base's pose at t_f, where it floated to
        twist = np.concatenate([rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.02, 0.02, 3)])
        arm = Arm(
            **{k: jnp.asarray(arm_d[k]) for k in ("d", "a", "alpha", "theta_offset", "T_mount")},
            T_tool=jnp.eye(4),
            q_min=jnp.full(7, -10.0),
            q_max=jnp.full(7, 10.0),
            qd_max=jnp.ones(7),
            qdd_max=jnp.ones(7),
            **{k: jnp.asarray(arm_d[k]) for k in ("link_mass", "link_com", "link_inertia")},
        )
        p = SimpleNamespace(
            arm=arm,
            base_mass=jnp.asarray(base["mass"]),
            base_inertia=jnp.asarray(base["inertia"]),
            q0=jnp.asarray(q0),
        )
        R0 = T0[:3, :3]
        xb0 = np.concatenate([R0 @ xi0[:3], R0 @ xi0[3:]])  # LVLH
        h_jax = np.asarray(
            kept_momentum(p, SimpleNamespace(ff_T=jnp.asarray(T0)[None], ff_xb=jnp.asarray(xb0)[None]))
        )
        worst_h = max(worst_h, np.max(np.abs(h_jax - h)) / np.max(np.abs(h)))
        J = kinematics.jacobian(arm, jnp.asarray(Tf), jnp.asarray(q_f))
        Js, rhs = floating_capture_system(
            p, J, jnp.asarray(Tf), jnp.asarray(h_jax), jnp.asarray(q_f), jnp.asarray(twist)
        )
        qd = np.linalg.lstsq(np.asarray(Js), np.asarray(rhs), rcond=None)[0]
        # Pinocchio: the base velocity at (q_f, θ̇) with the momentum kept.
        Ag = pin.ccrba(model, data, np.concatenate([pqf, q_f]), np.zeros(model.nv))
        xi = np.linalg.solve(Ag[:, :6], h - Ag[:, 6:] @ qd)
        Rf = Tf[:3, :3]
        xb = np.concatenate([Rf @ xi[:3], Rf @ xi[3:]])
        got = np.asarray(J) @ np.concatenate([xb, qd])
        worst = max(worst, np.max(np.abs(got - twist)) / np.max(np.abs(twist)))
        recoil.append(
            np.max(np.abs(np.asarray(J) @ np.concatenate([xb0, qd]) - twist)) / np.max(np.abs(twist))
        )
    assert worst_h < 1e-9, worst_h
    assert worst < 1e-9, worst
    assert np.median(recoil) > 0.1, recoil
