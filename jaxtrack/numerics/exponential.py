r"""The exponential integrator of the rollout: the linear part exact, the forcing convolved.

The model is split as

.. math:: \dot y = A y + g(t) + N(t, y), \qquad A = \partial f/\partial y\,(\text{rest, straight}),
          \quad g(t) = f(t, 0), \quad N = f - A y - g,

with ``A`` from ``jax.jacfwd`` of the very vector field that is integrated (per member: it
follows every parameter and the feedback gain), ``g`` the response-free forcing by the track
(curvature, cant and their rates, the rail's chord offsets at the guiding tires; a function of
time only) and ``N`` the remainder. While every guiding tire is in contact, every guide spring
inside its stop and no actuator saturated, ``N`` is only the small bilinear moment of the pivot
force on the beams (docs/model.md, D8); outside that regime it carries the nonlinear terms.

One step of length ``h`` on a fixed grid ``t_n = n h``:

.. math:: y_{n+1} = e^{hA} y_n + \underbrace{\int_0^h e^{(h-s)A}\,p_n(s)\,ds}_{F_n}
          + h\varphi_1 N_n + h\varphi_2 (N_n - N_{n-1})

* ``F_n``: the forcing replaced by the cubic ``p_n`` through ``g`` at ``t_{n-1} .. t_{n+2}``
  and integrated exactly with :math:`\varphi_1..\varphi_4(hA)` (exact for cubic forcing). It
  does not depend on the state, so all ``F_n`` are formed before the time loop, in one batched
  product.
* Breaks: the smoothed track's second cant derivative is a rectangular pulse and the curvature
  slope has kinks, at stations the track names (``Track.breaks``). There the forcing ``g`` at
  the C.G. jumps (``J``) or kinks (``D``); a polynomial through a jump integrates it at first
  order whatever its degree. The jump and kink are taken out of ``g`` as
  :math:`J H(t - t_b) + D (t - t_b)_+` and integrated exactly
  (:math:`a\varphi_1(aA)J + a^2\varphi_2(aA)D` over the part ``a`` of the step after the break;
  exactly by the cubic weights after it), so the interpolated remainder is smooth and the grid
  needs no step onto the break. The tires' stations cross breaks too; what remains of them
  (through the chord-offset quadrature) is below the error estimate's resolution and is
  counted by it.
* ``N``: second-order exponential Adams-Bashforth, one vector-field evaluation per step, the
  same evaluation that gives the saved outputs.

Error estimate (what the accuracy in newtons is checked against): the difference between this
scheme and its lower-order neighbour (quadratic forcing, exponential Euler for ``N``), carried
through the same exact linear propagator as a second state ``e``; its image in the four guide
spring forces, maximised over the run, is ``error_estimate`` [N]. It over-estimates the error
of the higher-order result that is returned (tests/test_rollout.py compares both with a
Dopri8 rtol-1e-10 reference).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxtrack.model.dynamics import (
    N_STATES,
    TrackSample,
    controller_force,
    controller_rates,
    lateral_acceleration,
    loads_at,
    plant_derivative,
    zero_sample,
)
from jaxtrack.numerics.phi import phi_functions

# Cubic Lagrange basis on the nodes sigma = -1, 0, 1, 2 (units of h), as monomials in sigma:
# row m, column j: coefficient of sigma^m in l_j(sigma).
_NODES = np.array([-1.0, 0.0, 1.0, 2.0])
_LAGRANGE = np.linalg.inv(np.vander(_NODES, 4, increasing=True)).astype(float)
# sigma (sigma - 1)(sigma - 2) = 2 sigma - 3 sigma^2 + sigma^3: the cubic's last Newton term
_CUBIC_TERM = np.array([0.0, 2.0, -3.0, 1.0])
#: Station offset [m] at which tabulated samples are read: the left limit at a break.
LEFT = 1e-6
#: Rungs of the squaring ladder used for the partial steps at breaks (h/2 .. h/2^LADDER).
LADDER = 6


class Table(NamedTuple):
    """The track as the exponential integrator reads it (see :func:`tabulate`).

    Attributes:
        grid: :class:`TrackSample` at the grid stations ``s0 + v t_k``, k = -1 .. N + 1,
            read at their left limit (leaves with a leading axis of N + 3).
        breaks: stations of the C.G. breaks [m], (B,).
        left, right: samples just left and right of each break (leaves (B, ...)).
        left_ds, right_ds: their derivatives along the track (same shapes) [per m].
    """

    grid: Any
    breaks: Any
    left: Any
    right: Any
    left_ds: Any
    right_ds: Any


def tabulate(sample_fn, grid_s, break_s) -> Table:
    """Tabulate ``sample_fn(s) -> TrackSample`` at the grid stations and around the breaks."""
    # The grid's samples are values only; the station derivative is needed on both sides of the
    # breaks alone (a jvp over the whole grid cost three times the values: 138 against 46 ms
    # for the paper run's 1340 samples of 17 stations each, measured).
    n_b = break_s.shape[0]
    grid = jax.vmap(sample_fn)(grid_s - LEFT)._replace(s=grid_s)
    s_b = jnp.concatenate([break_s - LEFT, break_s + LEFT])
    if n_b == 0:  # no breaks: empty leaves of the samples' shapes (no further evaluation)
        val = der = jax.tree.map(lambda q: q[:0], grid)
    else:
        val, der = jax.vmap(lambda s: jax.jvp(sample_fn, (s,), (jnp.ones_like(s),)))(s_b)

    def part(tree, a, b):
        return jax.tree.map(lambda q: q[a:b], tree)

    return Table(grid, break_s, part(val, 0, n_b), part(val, n_b, None),
                 part(der, 0, n_b), part(der, n_b, None))


class Result(NamedTuple):
    """What :func:`integrate` returns (per run)."""

    ys: Any  # (n_save, n) states at the save times
    observed: Any  # observe(...) at the save times, leading axis n_save
    ok: Any  # finite states and the propagator computed to full accuracy
    error_estimate: Any  # [N] guide-spring force error estimate, max over the run
    nonlinear_steps: Any  # steps taken outside the linear regime (contact, stop, saturation)
    linear_part: Any  # (n, n) A: the closed loop linearised at rest on straight level track


def _unclipped_command(m, y, inputs):
    """The command ``-K x`` (plus a reference's offset, for the curvature and cant in
    ``inputs``) before the actuator limit [N], (4,)."""
    if hasattr(m.controller, "unclipped"):  # a measurement-driven controller (its own states)
        return m.controller.unclipped(y)
    K = m.controller.K
    u = -(K @ (y[:4] if K.shape[1] == 4 else y[:N_STATES]))
    if m.controller.reference != "none":
        u = u + m.controller.offset(inputs, m.vehicle, m.speed)
    return u


def _evaluate(sample: TrackSample, y, m, linear: bool = False):
    """Right-hand side, loads and felt acceleration in one evaluation of the loads.

    ``linear``: the in-contact, inside-the-stop, unsaturated branches of every piecewise law
    (for the forcing ``g``; see :func:`~jaxtrack.model.dynamics.loads_at`).
    """
    if linear and hasattr(m.controller, "rates"):
        u, du = _unclipped_command(m, y, sample.inputs), None
    elif linear and m.controller is not None:
        u_cmd = _unclipped_command(m, y, sample.inputs)
        u, du = ((y[N_STATES:N_STATES + 4], (u_cmd - y[N_STATES:N_STATES + 4]) / m.controller.tau)
                 if m.controller.lag else (u_cmd, jnp.zeros(0, y.dtype)))
    else:
        u, du = controller_force(m.controller, y, m, sample.inputs)
    L = loads_at(sample, y[:N_STATES], u, m.vehicle, m.speed, linear)
    du = controller_rates(m.controller, y, L, du, m.vehicle, m.speed)
    f = jnp.concatenate([plant_derivative(y[:N_STATES], L, m.vehicle, m.speed), du])
    return f, L, lateral_acceleration(L, m.vehicle)


def _linear_regime(L, y, m):
    """Whether every guiding tire is in contact, every spring inside its stop and no actuator
    saturated (then the remainder N is only the small bilinear pivot moment)."""
    p = m.vehicle
    tire = jnp.all(L.tire_force > p.contact_width) & jnp.all(
        p.K_gw * L.tire_deflection > p.contact_width)
    spring = jnp.all(jnp.abs(L.spring_deflection) < p.u_stop - p.stop_width)
    ok = tire & spring
    if m.controller is not None:
        u_cmd = _unclipped_command(m, y, L)
        ok = ok & jnp.all(jnp.abs(u_cmd) < m.controller.u_max)
    return ok


def _partial_response(A, rungs, h, a, J, D):
    r"""``\int_0^a e^{(a-s)A} (J + D s)\,ds`` for each break: the response over the part ``a``
    of a step after a jump ``J`` and kink ``D`` of the forcing, (B, n).

    ``a`` is cut into the rungs ``h/2, h/4, ..., h/2^L`` of the squaring ladder (their
    phi-functions come with the step's own) and a remainder below ``h/2^L``, taken by its
    second-order Taylor polynomial (relative error ``(r |lambda|)^3/6``, below 1e-3 for the
    fastest mode at the default 10 ms step). No matrix function per break.
    """
    unit = h / 2**LADDER
    units = a / unit
    c = jnp.floor(units).astype(int)
    r = ((units - c) * unit)[:, None]
    z = r * J + 0.5 * r**2 * (J @ A.T + D)

    # The rungs from h/2^LADDER up (bit i of c says whether rung h/2^(LADDER-i) is taken), as
    # one lax.scan rather than LADDER copies of the update in the program.
    j = np.arange(LADDER, 0, -1)
    bits = ((c[None, :] >> np.arange(LADDER)[:, None]) & 1).astype(bool)[..., None]
    dts = h / 2.0**j

    def rung(carry, xs):
        z, u = carry
        bit, dt, E_j, P1, P2 = xs
        z_new = z @ E_j.T + dt * (J + D * u) @ P1.T + dt**2 * D @ P2.T
        return (jnp.where(bit, z_new, z), jnp.where(bit, u + dt, u)), None

    (z, _), _ = jax.lax.scan(rung, (z, r), (bits, dts, *(rungs[k][j - 1] for k in range(3))))
    return z


class Forcing(NamedTuple):
    """The state-free part of the step (see :func:`forcing`)."""

    A: Any  # (n, n) linear part
    E: Any  # e^{hA}
    M1: Any  # h phi_1(hA)
    M2: Any  # h phi_2(hA)
    F: Any  # (N, n) exact response of each step to the forcing
    dF: Any  # (N, n) the cubic term of F (error estimate)
    G: Any  # (N + 3, n) forcing g at the grid points t_{-1} .. t_{N+1}
    C_F: Any  # (4, n) guide-spring forces per unit of each state [N per state unit]
    ok: Any


def forcing(m, t1, n_save: int, substeps: int, table: Table, max_squarings: int = 8) -> Forcing:
    """Linear part, propagators and the per-step forcing response of the grid."""
    n_int = (n_save - 1) * substeps
    n = m.n_states
    h = t1 / n_int
    dtype = jnp.result_type(float)

    # One vmapped jvp of the all-in-contact right-hand side at y = 0 gives everything the
    # forcing stage reads of the model (one copy of the loads in the program, not one for the
    # Jacobian and one for the forcing): rows 0..n-1 are the state directions at rest on
    # straight level track (the linear part A and the spring forces per state C_F); then the
    # forcing g at the grid, and g with its station derivative on both sides of every break.
    def rhs(sample, y):  # right-hand side and guide-spring forces
        f, L, _ = _evaluate(sample, y, m, linear=True)
        return f, L.spring_force

    n_g, n_b = table.grid.s.shape[0], table.breaks.shape[0]
    cat = lambda *ts: jax.tree.map(lambda *q: jnp.concatenate(q), *ts)
    rest = jax.tree.map(lambda q: jnp.broadcast_to(q, (n,) + q.shape), zero_sample(dtype))
    zeros = jax.tree.map(jnp.zeros_like, table.grid)
    samples = cat(rest, table.grid, table.left, table.right)
    d_samples = cat(jax.tree.map(jnp.zeros_like, rest), zeros, table.left_ds, table.right_ds)
    dy = jnp.concatenate([jnp.eye(n, dtype=dtype), jnp.zeros((n_g + 2 * n_b, n), dtype)])
    (val, _), (der, d_spring) = jax.vmap(lambda s, ds, v: jax.jvp(
        rhs, (s, jnp.zeros(n, dtype)), (ds, v)))(samples, d_samples, dy)
    A, C_F = der[:n].T, d_spring[:n].reshape(n, -1).T  # C_F: spring forces per state
    val, der = val[n:], der[n:] * m.speed  # d g / dt = v d g / ds along the track
    phis, rungs, ok_phi = phi_functions(h * A, 4, max_squarings, ladder=LADDER)
    E = phis[0]
    M1, M2 = h * phis[1], h * phis[2]
    mono = [h * math.factorial(k) * phis[k + 1] for k in range(4)]  # int e^{(h-s)A} sigma^k
    W = [sum(_LAGRANGE[k, j] * mono[k] for k in range(4)) for j in range(4)]
    W_err = sum(_CUBIC_TERM[k] * mono[k] for k in range(4)) / 6.0

    # Forcing at the grid (k = -1 .. N + 1) and at the breaks (of the all-in-contact model: a
    # tire may be off at y = 0).
    G = val[:n_g]  # (N + 3, n)
    J = val[n_g + n_b:] - val[n_g:n_g + n_b]  # (B, n)
    D = der[n_g + n_b:] - der[n_g:n_g + n_b]
    t_b = (table.breaks - m.s0) / m.speed  # (B,): differentiable (the jumps move with it)
    t_k = (jnp.arange(n_int + 3) - 1.0) * h
    t_read = t_k - LEFT / m.speed  # where the samples were read
    # Sums over the breaks already passed, as step functions of the grid index k: the breaks
    # sorted by their first index, their running sums (over the B breaks), and at each k the
    # sum up to the last break with first <= k (a binary search). A running sum over the grid
    # instead (scatter, then cumsum along the N steps) cost 0.6 ms per member at N = 256 on the
    # CPU, where XLA's cumulative sum is a reduce-window over the whole axis.
    def passed(first, vals, length):  # vals: (B, n) terms, stacked: one search for them all
        first = jnp.clip(first, 0, length)
        order = jnp.argsort(first, stable=True)
        stacked = jnp.concatenate([v[order] for v in vals], axis=1)
        sums = jnp.concatenate([jnp.zeros((1, stacked.shape[1]), dtype),
                                jnp.cumsum(stacked, axis=0)])
        out = sums[jnp.searchsorted(first[order], jnp.arange(length), side="right")]
        return jnp.split(out, len(vals), axis=1)

    k_after = jnp.searchsorted(t_read, t_b, side="right")  # first sample read after t_b
    n_k = t_k.shape[0]
    pJ, pD, pDt = passed(k_after, (J, D, D * t_b[:, None]), n_k)
    Gc = G - pJ - t_k[:, None] * pD + pDt

    # Stencil products: F_n = sum_j W_j g_c(t_{n-1+j}), n = 0 .. N - 1 (one batched product).
    F = sum(Gc[j:j + n_int] @ W[j].T for j in range(4))
    dF = ((Gc[3:] - 3 * Gc[2:-1] + 3 * Gc[1:-2] - Gc[:-3]) @ W_err.T)
    # Exact response to the jump terms: the part a of the step holding the break, then every
    # full step after it. A break within 1e-9 h of a grid point is on it (no partial step).
    t_n = t_k[1:n_int + 1]
    q = t_b / h
    on_grid = jnp.abs(q - jnp.round(q)) < 1e-9
    n_b = jnp.where(on_grid, jnp.round(q), jnp.floor(q)).astype(int)  # step holding the break
    first_full = jnp.where(on_grid, n_b, n_b + 1)
    alpha = J @ M1.T + D @ M2.T * h  # (B, n): h phi1 J + h^2 phi2 D
    beta = D @ M1.T  # h phi1 D, times (t_n - t_b)
    pa, pb, pbt = passed(first_full, (alpha, beta, beta * t_b[:, None]), n_int)
    F = F + pa + t_n[:, None] * pb - pbt
    a_b = jnp.clip((n_b + 1 - q) * h, 0.0, h)
    partial = ~on_grid & (n_b >= 0) & (n_b < n_int)
    n_b = jnp.clip(n_b, 0, n_int - 1)
    corr = _partial_response(A, rungs, h, a_b, J, D)
    F = F.at[n_b].add(jnp.where(partial[:, None], corr, 0.0))
    return Forcing(A, E, M1, M2, F, dF, G, C_F, ok_phi)


def integrate(m, t1, n_save: int, substeps: int, table: Table, observe, y0=None,
              max_squarings: int = 8) -> Result:
    """Integrate model ``m`` (a :class:`~jaxtrack.Model`) over ``[0, t1]`` on the fixed grid of
    ``(n_save - 1) * substeps`` steps, saving ``observe(L, a, y)`` at the ``n_save`` save times.

    ``table`` holds the track at the grid's stations (:func:`tabulate`), so the time loop never
    evaluates the track. Pure, jit/vmap/grad friendly (reverse mode through ``lax.scan``).
    """
    n_int = (n_save - 1) * substeps
    n = m.n_states
    dtype = jnp.result_type(float)
    y0 = jnp.zeros(n, dtype) if y0 is None else y0
    fc = forcing(m, t1, n_save, substeps, table, max_squarings)
    A, E, M1, M2, F, dF, G, C_F = fc.A, fc.E, fc.M1, fc.M2, fc.F, fc.dF, fc.G, fc.C_F
    grid = jax.tree.map(lambda q: q[1:], table.grid)  # samples at t_0 .. t_N
    g_grid = G[1:]

    def step(carry, xs):
        y, N_prev, e, est, nl, first = carry
        F_n, dF_n, sample, g_n = xs[:4]
        # the flag of a step that counts (False: the end point's evaluation)
        count = xs[4] if len(xs) > 4 else True
        f, L, acc = _evaluate(sample, y, m)
        N_n = f - A @ y - g_n
        N_prev = jnp.where(first, N_n, N_prev)
        dN = M2 @ (N_n - N_prev)
        y_new = E @ y + F_n + M1 @ N_n + dN
        e_new = E @ e + dF_n + dN
        est = jnp.maximum(est, jnp.max(jnp.abs(C_F @ e)))
        nl = nl + (count & ~_linear_regime(L, y, m)).astype(int)
        return (y_new, N_n, e_new, est, nl, jnp.zeros((), bool)), (observe(L, acc, y), y)

    def interval(carry, xs):  # one save interval; its first sub-step's evaluation is saved
        carry, (outs, ys) = jax.lax.scan(step, carry, xs)
        return carry, (jax.tree.map(lambda o: o[0], outs), ys[0])

    zero = jnp.zeros(n, dtype)
    carry0 = (y0, zero, zero, jnp.zeros((), dtype), jnp.zeros((), int), jnp.ones((), bool))
    if substeps == 1:
        # One loop of N + 1 steps, not a loop of one-step loops: its last step evaluates the
        # end point (its state update is discarded), so the program holds one copy of the
        # loads evaluation instead of a second one after the loop (smaller, faster to compile).
        pad = lambda q: jnp.concatenate([q, jnp.zeros((1,) + q.shape[1:], q.dtype)])
        counts = jnp.arange(n_int + 1) < n_int
        xs = (pad(F), pad(dF), jax.tree.map(lambda q: q[:n_int + 1], grid),
              g_grid[:n_int + 1], counts)
        carry, (observed, ys) = jax.lax.scan(step, carry0, xs)
        est = carry[3]
    else:
        shape = (n_save - 1, substeps)
        xs = (F.reshape(shape + F.shape[1:]), dF.reshape(shape + dF.shape[1:]),
              jax.tree.map(lambda q: q[:n_int].reshape(shape + q.shape[1:]), grid),
              g_grid[:n_int].reshape(shape + (n,)))
        carry, (outs, ys) = jax.lax.scan(interval, carry0, xs)
        y_end, _, e_end, est = carry[:4]
        _, L_end, a_end = _evaluate(jax.tree.map(lambda q: q[n_int], grid), y_end, m)
        est = jnp.maximum(est, jnp.max(jnp.abs(C_F @ e_end)))
        out_end = observe(L_end, a_end, y_end)
        observed = jax.tree.map(lambda o, last: jnp.concatenate([o, last[None]]), outs, out_end)
        ys = jnp.concatenate([ys, y_end[None]])
    nl = carry[4]
    ok = fc.ok & jnp.all(jnp.isfinite(ys)) & jnp.isfinite(est)
    return Result(ys, observed, ok, est, nl, A)
