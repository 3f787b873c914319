"""What each term of the NOISBPP sample clouds costs (issue 24), in ns per
sample: the cloud's forward kinematics alone, then the FK with each term
the costs read (the pose error, the clearance to the target, the clearance
to the base, the manipulability), and the two guided cost functions whole
(``planner.config_cost``, three clouds: waypoints, segment midpoints,
braking points; ``planner.velocity_cost``, one cloud and its segment
profiles), each a loop-free program over a batch of scenarios, timed in
alternating rounds in one process (this machine's speed drifts).

    python benchmarks/cloud_terms.py
    python benchmarks/cloud_terms.py --rounds 9 --json benchmarks/cloud-terms-cpu2.json

Every scenario of the batch has its own base pose (a random rotation and
offset), previous waypoint and aim, passed as data as the program's are,
so that XLA cannot fold a constant pose into the kernels (an identity
rotation's products by 0 and 1).

From the two whole cost functions it derives the time the clouds of one
scenario need, (N_int − 1) steps of N_S configurations and N_S velocities,
and the scenarios/s per device that this alone allows, and the clouds'
share of the campaign program timed in the same rounds (one device, a
batch of ``batch``). The program runs those N_int − 1 steps: until
3cdbaaa it also computed the padding steps of ``noisbpp.approach``'s last
block, which ``noisbpp.masked_step`` now skips.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def sample_clouds(camp, seed: int = 0):
    """``(p, data, dt)``: the planner parameters of ``camp``'s base scenario
    and, for each of its ``batch`` scenarios, one cloud of N_S
    configurations and one of N_S velocities with that scenario's own base
    pose (a random rotation, 3 m out), previous waypoint and rate, aim and
    Jacobian, as data: ``data = (q, qd, q_prev, qd_prev, Tb, T_aim, J)``,
    each with a leading batch axis (the arguments of ``cost_kernels``'
    functions). Shared with ``bench.py``'s kernel rate."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxplan import kinematics
    from jaxplan.scenario import plan_params, scenario_values

    s = camp.scenario
    p = plan_params(s, {k: jnp.asarray(v) for k, v in scenario_values(s).items()})
    B, n_s, N = camp.batch, s.planner.n_samples, len(s.arm.q0)
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(p.arm.q_min), np.asarray(p.arm.q_max)
    q = jnp.asarray(lo[None, :, None] + (hi - lo)[None, :, None] * rng.random((B, N, n_s)))
    qd = jnp.asarray(0.01 * rng.standard_normal((B, N, n_s)))
    q_prev = jnp.asarray(lo + (hi - lo) * rng.random((B, N)))
    qd_prev = jnp.asarray(0.01 * rng.standard_normal((B, N)))
    Rb = np.linalg.qr(rng.standard_normal((B, 3, 3)))[0]  # a rotation per scenario (QR of a Gaussian)
    Tb = np.tile(np.eye(4), (B, 1, 1))
    Tb[:, :3, :3], Tb[:, :3, 3] = Rb, Rb @ np.array([0.0, -3.0, 0.0])
    Tb = jnp.asarray(Tb)
    T_aim = jax.vmap(lambda T: kinematics.forward(p.arm, T, p.q0))(Tb)
    J = jax.vmap(lambda T: kinematics.jacobian(p.arm, T, p.q0))(Tb)
    return p, (q, qd, q_prev, qd_prev, Tb, T_aim, J), jnp.asarray(2.0)


def cost_kernels(p, dt, guided: bool) -> dict:
    """The two cost functions of one scenario's clouds, ``"config"``
    (``planner.config_cost``) and ``"velocity"`` (``planner.velocity_cost``),
    each a function of ``sample_clouds``' per-scenario data, with the
    guided mode's terms or the seed's plain ones."""
    import jax.numpy as jnp

    from jaxplan import planner

    def config(qq, _qd, qp, vp, Tb, Ta, _J):
        return planner.config_cost(p, dt, guided, qq, qp, vp, Tb, Ta, 0.5)

    def velocity(_qq, qdd, qp, vp, Tb, _Ta, J):
        z6 = jnp.zeros(6)
        q_k = qp + vp * dt
        return planner.velocity_cost(p, dt, guided, qdd, qp, vp, q_k, J[:, 6:], J[:, :6], z6, z6, 0.5, Tb)

    return {"config": config, "velocity": velocity}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    os.environ["JAXPLAN_NO_CACHE"] = "1"
    import jaxplan

    jaxplan.enable_x64()
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxplan import kinematics
    from jaxplan.campaign import load_campaign
    from jaxplan.planner.clearance import clearances_soa, norm_l
    from jaxplan.planner.costs import _orientation_error_soa
    from jaxplan.program import _program, program_values

    camp = load_campaign(a.campaign)
    s = camp.scenario
    p, data, dt = sample_clouds(camp)
    B, n_s = camp.batch, s.planner.n_samples
    arm = p.arm
    guided = cost_kernels(p, dt, True)

    def fk(qq, _qd, _qp, _vp, Tb, _Ta, _J):
        pe = kinematics.frames_soa(arm, Tb, qq)[3]
        return pe[0] + pe[1] + pe[2]

    def fk_pose(qq, _qd, _qp, _vp, Tb, Ta, _J):
        _, _, R, pe = kinematics.frames_soa(arm, Tb, qq)
        return norm_l([Ta[i, 3] - pe[i] for i in range(3)]) + _orientation_error_soa(R, Ta[:3, :3])

    def fk_target(qq, _qd, _qp, _vp, Tb, _Ta, _J):
        o, _, _, pe = kinematics.frames_soa(arm, Tb, qq)
        return clearances_soa(p, Tb, o + [pe])[0]

    def fk_base(qq, _qd, _qp, _vp, Tb, _Ta, _J):
        o, _, _, pe = kinematics.frames_soa(arm, Tb, qq)
        return clearances_soa(p, Tb, o + [pe])[1]

    def fk_w(qq, _qd, _qp, _vp, Tb, _Ta, _J):
        o, z, _, pe = kinematics.frames_soa(arm, Tb, qq)
        return kinematics.manipulability_soa(o, z, pe)

    kernels = {
        "fk": fk,
        "fk + pose error": fk_pose,
        "fk + target clearance": fk_target,
        "fk + base clearance": fk_base,
        "fk + manipulability": fk_w,
        "config_cost (guided, 3 clouds)": guided["config"],
        "velocity_cost (guided)": guided["velocity"],
    }
    fns = {n: jax.jit(jax.vmap(f)) for n, f in kernels.items()}
    for f in fns.values():
        jax.block_until_ready(f(*data))

    gp = camp.grid()[0]
    prog = _program(camp, gp)
    base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    g0 = jnp.asarray(0, jnp.int32)

    def run_program(r):
        ids = jnp.asarray(np.arange(r * B, (r + 1) * B), jnp.int32)
        return prog(base, g0, ids)

    jax.block_until_ready(run_program(10_000))
    ts = {n: [] for n in fns} | {"program": []}
    for r in range(a.rounds):
        for n, f in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(*data))
            ts[n].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        jax.block_until_ready(run_program(r))
        ts["program"].append(time.perf_counter() - t0)
    med = {n: float(np.median(v)) for n, v in ts.items()}
    ns = {n: med[n] / (B * n_s) * 1e9 for n in fns}
    steps = s.planner.n_int - 1
    pair_ns = ns["config_cost (guided, 3 clouds)"] + ns["velocity_cost (guided)"]
    cloud_ms = steps * n_s * pair_ns * 1e-6
    prog_ms = med["program"] / B * 1e3
    out = {
        "campaign": os.path.relpath(a.campaign, ROOT),
        "rounds": a.rounds,
        "batch": B,
        "n_samples": n_s,
        "steps": steps,
        "jax": jax.__version__,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "ns_per_sample": {n: round(v, 2) for n, v in ns.items()},
        "clouds_ms_per_scenario": round(cloud_ms, 3),
        "clouds_allow_scenarios_per_s": round(1e3 / cloud_ms, 1),
        "program_ms_per_scenario": round(prog_ms, 3),
        "program_scenarios_per_s": round(1e3 / prog_ms, 1),
        "clouds_share_of_program": round(cloud_ms / prog_ms, 3),
    }
    w = max(len(n) for n in ns)
    for n, v in ns.items():
        print(f"{n:<{w}}  {v:7.1f} ns/sample")
    print(
        f"clouds of one scenario ({steps} steps x {n_s} x 2 samples): {cloud_ms:.3f} ms, "
        f"alone {1e3 / cloud_ms:.0f} scenarios/s; the program: {prog_ms:.3f} ms "
        f"({1e3 / prog_ms:.0f} scenarios/s); the clouds {100 * cloud_ms / prog_ms:.0f}% of it"
    )
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
