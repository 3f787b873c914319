"""Phase 1, the timeline: everything that does not depend on the arm. The
target's torque-free tumble (eqs. 13–15, ``attitude.propagate``) on the
guidance grid, the station, the adaptive LQR/APF guidance of the base to it
(seed §3.1, eqs. 5, 20–21; ``guidance.simulate``) and the LOS attitude
(``base_pose``) that gives the base's pose at every step.

Time grid. Everything lives on the guidance step ``dt``: ``Δt_int`` and the
window are whole multiples of it (checked when the scenario is built), so the
base and target states at the planner's instants are exact samples, not
interpolations.

Station (``PlanParams.face_grasp``, scenario key ``guidance.station_mode``):
the target's tumble does not depend on the chaser, so it is propagated
first; in ``"facing"`` mode (default) the base holds ``‖guidance.station‖``
from the target along the direction the grasp point faces most often
(``select_station``), so that the grasp comes round in front of the arm;
``"fixed"`` holds at ``guidance.station`` as given, with one guidance pass.
In facing mode the direction is counted over the expected capture window,
from a first pass of the guidance to the configured station.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import attitude, guidance, los
from ..potential import safe_norm
from ..target import grasp_state
from .params import PlanParams, PlanStatic

STATION_STRIDE = 10  # guidance steps between candidate station directions
STATION_CONE_DEG = 20.0  # a grasp direction within this angle counts as "facing"
STATION_CHUNK = 16  # horizon steps per iteration of the station count's scan


def select_station(r_grasp, station, i_lo=None, i_hi=None):
    """Station facing the grasp point's path: ``‖station‖`` along the grasp
    direction that the grasp point visits most often over rows
    ``i_lo .. i_hi`` of the horizon (default: all of it).

    The target's tumble is known before the approach (it is estimated during
    the inspection phase), so the chaser can choose where on the stand-off
    sphere to hold. Candidates are the grasp directions ``r̂_gr(t)`` every
    ``STATION_STRIDE`` steps; each is scored by the fraction of the horizon
    during which the grasp direction lies within ``STATION_CONE_DEG`` of it,
    and the best is kept (ties: the earliest). For a precessing target every
    point of the grasp's cone scores the same and the grasp passes in front
    of the arm once per precession period; for a grasp near the spin axis it
    stays in front all the time.

    Args:
      r_grasp: (n, 3) grasp-point positions in LVLH over the horizon, m.
      station: (3,) configured station; only its norm is used.
      i_lo, i_hi: () int, the rows counted (the expected capture window);
        candidates outside them are never chosen.
    """
    rows = jnp.arange(r_grasp.shape[0])
    inside = jnp.ones(r_grasp.shape[0], bool)
    if i_lo is not None:
        inside = (rows >= i_lo) & (rows <= i_hi)
    u = r_grasp / jnp.maximum(safe_norm(r_grasp)[:, None], 1e-12)
    cand = u[::STATION_STRIDE]
    cand_in = inside[::STATION_STRIDE]
    u = jnp.where(inside[:, None], u, 0.0)  # a zero row is never within the cone
    cos_cone = jnp.cos(jnp.deg2rad(STATION_CONE_DEG))
    # A scan over the horizon in chunks of STATION_CHUNK steps, each step's
    # comparison with every candidate added to the counts as it is made
    # (unrolled in the chunk): nothing of size candidates × steps is ever
    # materialised. A tensor of the comparisons, reduced over the steps,
    # took 8× longer on a CPU: XLA writes it out (100 MB per 100
    # scenarios) and tree-reduces it (issue 12). A zero row pads the
    # horizon; it is never within the cone.
    C = STATION_CHUNK
    n = -(-u.shape[0] // C)
    u_c = jnp.pad(u, ((0, n * C - u.shape[0]), (0, 0))).reshape(n, C, 3)
    cT = cand.T

    def count(acc, b):
        for i in range(C):
            cos_uc = cT[0] * b[i, 0] + cT[1] * b[i, 1] + cT[2] * b[i, 2]
            acc = acc + (cos_uc > cos_cone).astype(jnp.int32)
        return acc, None

    score, _ = jax.lax.scan(count, jnp.zeros(cand.shape[0], jnp.int32), u_c)  # steps within the cone
    score = jnp.where(cand_in, score, -1)
    return safe_norm(station) * cand[jnp.argmax(score)]


class Timeline(NamedTuple):
    """Phase 1: everything that does not depend on the arm."""

    tq: jax.Array  # (n+1, 4) target attitude on the guidance grid
    tw: jax.Array  # (n+1, 3) target body rate, rad/s
    station: jax.Array  # (3,) the station the base holds, LVLH, m
    gres: guidance.GuidanceResult
    i_arrival: jax.Array  # () int, guidance row of the arrival (clipped to the horizon)
    m: jax.Array  # () int, guidance steps per Δt_int
    dt_int: jax.Array  # () s
    # Free-floating (``chaser.mode``; ``floating``): the base's pose and twist
    # on the guidance rows ff_i0 … ff_i0 + M − 1 of the arm phase, in place of
    # the LOS pose that guidance holds. None: the base holds it (free-flying).
    ff_i0: jax.Array | None = None  # () int
    ff_T: jax.Array | None = None  # (M, 4, 4) base -> LVLH
    ff_xb: jax.Array | None = None  # (M, 6) [ṙ; ω], LVLH


def window_start(p: PlanParams, static: PlanStatic, i_arrival, m):
    """Guidance row of the capture window's first instant: the earliest
    instant, N_int·Δt_int (m rows each) after the arrival, plus window[0]."""
    return i_arrival + static.n_int * m + jnp.round(p.window[0] / p.guidance.dt).astype(jnp.int32)


def facing_station(p: PlanParams, static: PlanStatic, tq, i_arrival, m):
    """The facing-mode station: ``select_station`` over the grasp point's
    path on the attitude rows ``tq``, counted over the capture window that
    an arrival at row ``i_arrival`` leads to (``window_start``)."""
    r_grasp = jax.vmap(lambda q: jnp.sum(attitude.dcm(q) * p.grasp_p[:, None], axis=0))(tq)
    i_lo = window_start(p, static, i_arrival, m)
    i_hi = i_lo + jnp.round((p.window[1] - p.window[0]) / p.guidance.dt).astype(jnp.int32)
    return select_station(r_grasp, p.guidance.station, i_lo, i_hi)


# The gain table of the first guidance pass, which only estimates the
# arrival row the station is chosen for (issue 24). Against the flown pass's
# 64 nodes, the arrival row of 1,000 scenarios of each of envisat, fast-tumble,
# face-py, envisat-ns16 and bench was the same with 32 nodes on all 5,000,
# off by one row on 2 with 24 and on 16 with 16 (the table is ~70% of a
# pass; docs/scaling.md).
ARRIVAL_GAIN_NODES = 32


def timeline(p: PlanParams, static: PlanStatic) -> Timeline:
    """Target tumble, station and base guidance over the whole horizon."""
    g = p.guidance
    n_total = static.grid.n_steps
    tq, tw = attitude.propagate(p.inertia, p.tq0, p.omega0, g.dt, n_total)
    m = jnp.maximum(jnp.round(p.dt_int / g.dt).astype(jnp.int32), 1)
    m = jnp.minimum(m, static.max_steps_int)
    grid = static.grid
    tab = guidance.shared_table(g.n, grid.gain_nodes) if grid.gain_nodes and grid.shared_gain else None
    # Both passes' exact discretisation, computed once: inside the cond
    # below it was a second copy of the matrix exponential in the program
    # (the smoke program's XLA kernels 1,563 -> 1,476 without it, issue 24).
    disc = guidance.discretisation(g)

    def facing():
        # The station is chosen for the capture window, which starts
        # N_int·Δt_int after the arrival; a first pass of the guidance (to
        # the configured station) gives the arrival. Over the whole horizon
        # instead, the choice is dominated by the approach, and where the
        # fixture's motion changes (a tumble near the intermediate axis) it
        # faced elsewhere during the window: 15 of 200 scenarios with the
        # fixture on the intermediate face (+y) never reachable (issue 12).
        # Only the grasp point's position is needed at every step; the full
        # grasp state and base pose are built at the few steps the planner
        # reads (issue 6).
        # This pass gives nothing but its arrival row, so its gain table has
        # ARRIVAL_GAIN_NODES nodes, not the flown pass's 64, and it stops at
        # the batch's last arrival (``guidance.arrival_row``: the same row;
        # the arrivals come in the first third of the default horizon).
        # With the orbit's shared table (``grid.shared_gain``) both passes
        # read the one table, and the first costs only its steps.
        grid0 = static.grid
        if grid0.gain_nodes and tab is None:
            grid0 = grid0._replace(gain_nodes=min(grid0.gain_nodes, ARRIVAL_GAIN_NODES))
        i_arr0 = jnp.minimum(guidance.arrival_row(g, grid0, tab, disc), n_total)
        return facing_station(p, static, tq, i_arr0, m)

    # A cond, not a select: in "fixed" mode the first guidance pass and the
    # station count are not computed at all (the campaign program's mode is
    # a constant). Under a vmap whose lanes mix the modes, JAX turns it
    # into a select of both, as it must.
    station = jax.lax.cond(p.face_grasp, facing, lambda: g.station)
    gres = guidance.simulate(g._replace(station=station), static.grid, tab, disc)
    return Timeline(
        tq=tq,
        tw=tw,
        station=station,
        gres=gres,
        i_arrival=jnp.minimum(gres.i_arrival, n_total),
        m=m,
        dt_int=m * g.dt,
    )


def base_pose(x):
    """Base transform (4×4) and twist [ṙ; ω] (LVLH) from a CW state row."""
    R, w = los.los_attitude(x[:3], x[3:])
    T = jnp.eye(4, dtype=x.dtype).at[:3, :3].set(R).at[:3, 3].set(x[:3])
    return T, jnp.concatenate([x[3:], w])


def grasp_at(p: PlanParams, tl: Timeline, i):
    i = jnp.clip(i, 0, tl.tq.shape[0] - 1)
    return grasp_state(tl.tq[i], tl.tw[i], p.grasp_p, p.grasp_R)


def base_at(tl: Timeline, i):
    """Base transform and twist [ṙ; ω] (LVLH) at guidance row i: the LOS
    pose of the guidance state, or where ``tl`` is free-floating and i is
    in the arm phase, the pose the base floats to."""
    T, xb = base_pose(tl.gres.x[jnp.clip(i, 0, tl.gres.x.shape[0] - 1)])
    if tl.ff_T is None:
        return T, xb
    j = i - tl.ff_i0
    inside = (j >= 0) & (j < tl.ff_T.shape[0])
    j = jnp.clip(j, 0, tl.ff_T.shape[0] - 1)
    return jnp.where(inside, tl.ff_T[j], T), jnp.where(inside, tl.ff_xb[j], xb)
