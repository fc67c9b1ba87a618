"""Integration of the vehicle model with diffrax, failure reporting, and the Trajectory.

Solver choice (docs/model.md, "Numerics"; measured in tests/test_simulate.py): the balance
beams (25 kg on 2 x 320 kN/m guiding tires) put eigenvalues near -730 1/s beside body modes
near 10 rad/s, a stiffness ratio of about 70: mild. The explicit ``Tsit5`` is then held to
~3.3 ms steps by stability (3.7k steps for the 12 s paper run, nearly independent of the
tolerance), while the implicit ``Kvaerno5`` takes ~500 steps at rtol 1e-7 but costs a Jacobian
and Newton iterations per step, compiles 3x longer, and its step size collapses when the
tolerance is tightened to 1e-9 (its Newton convergence test fails at round-off level at the
rest state). At equal accuracy the run times are equal, so the default is Tsit5 with
rtol 1e-8, atol 1e-11 (states within 2e-7 of a Dopri8 rtol-1e-12 reference, relative to
each state's range; guide forces to ~1e-5 N); Kvaerno5 remains selectable.
"""

from __future__ import annotations

import math
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._dynamics import N_STATES, STATE_NAMES, Loads, Model, outputs, vector_field

SOLVERS = {
    "kvaerno5": diffrax.Kvaerno5,
    "kvaerno3": diffrax.Kvaerno3,
    "tsit5": diffrax.Tsit5,
    "dopri8": diffrax.Dopri8,
}


class SimulationError(RuntimeError):
    """A single simulation failed (solver failure or a non-finite state)."""


IMPLICIT = ("kvaerno5", "kvaerno3")


class SolverSettings(eqx.Module):
    """Static integration settings (never traced; changing them recompiles).

    Attributes:
        solver: one of ``tsit5`` (default), ``kvaerno5``, ``kvaerno3`` (implicit), ``dopri8``.
        rtol, atol: tolerances of the PI step-size controller (atol in state units: m, m/s,
            rad, rad/s; the states are of order 1e-4..1e-2).
        max_steps: step limit of one solve.
        dtmax: largest step [s]; default (None) 3 ms for the explicit solvers, 50 ms for the
            implicit ones. Tsit5's stability interval on the negative real axis is about
            [-3.5, 0] and the fastest beam eigenvalue is about -730 1/s, so steps above ~4.8 ms
            are unstable: capped at 3 ms the controller no longer lets round-off grow for a few
            steps before rejecting (measured on the paper run: rejected steps fall from ~900 to
            ~40 at the same accepted-step count and accuracy).
    """

    solver: str = eqx.field(static=True, default="tsit5")
    rtol: float = eqx.field(static=True, default=1e-8)
    atol: float = eqx.field(static=True, default=1e-11)
    max_steps: int = eqx.field(static=True, default=200_000)
    dtmax: float | None = eqx.field(static=True, default=None)

    def __check_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {sorted(SOLVERS)}, got {self.solver!r}")
        for name in ("rtol", "atol", "dtmax"):
            v = getattr(self, name)
            if v is None:
                continue
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"SolverSettings.{name} = {v} must be positive and finite")

    @property
    def max_step(self) -> float:
        """The step cap in use [s] (see ``dtmax``)."""
        if self.dtmax is not None:
            return self.dtmax
        return 0.05 if self.solver in IMPLICIT else 0.003


def solve(model: Model, t1, n_save: int, settings: SolverSettings, y0=None):
    """Integrate ``model`` from 0 to ``t1`` [s], saving ``n_save`` equally spaced states.

    Pure and jit/vmap/grad-friendly; never raises on values (``throw=False``): the caller
    inspects ``sol.result``. Returns the diffrax ``Solution``.
    """
    if y0 is None:
        y0 = jnp.zeros(model.n_states)
    ts = jnp.linspace(0.0, 1.0, n_save) * t1
    solver = SOLVERS[settings.solver]()
    pid = diffrax.PIDController(rtol=settings.rtol, atol=settings.atol,
                                dtmax=settings.max_step)
    # The track inputs are only piecewise smooth: d2cant/ds2 and dcurvature/ds jump where the
    # smoothing window meets a segment boundary. Stepping exactly onto those instants keeps
    # the error estimate meaningful; without it Kvaerno5's step size collapses at the first
    # one (measured: step size underflow at the start of the transition).
    controller = diffrax.ClipStepSizeController(pid, jump_ts=jump_times(model))
    return diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, t0=0.0, t1=t1, dt0=1e-3, y0=y0, args=model,
        saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
        max_steps=settings.max_steps, throw=False)


def jump_times(model: Model):
    """Times [s] at which the smoothed track inputs are not smooth (sorted)."""
    b = model.track.segment_boundaries()
    h = model.track.smoothing / 2
    stations = jnp.sort(jnp.concatenate([b - h, b + h]))
    # Where the solver steps is not part of the solution's derivative: without the
    # stop_gradient, d/d(speed) picked up the derivative of the step placement (measured: wrong
    # sign and magnitude). Known limit: the inputs' steps in d2cant/ds2 move with the speed,
    # and pointwise AD misses that, so speed derivatives across a breakpoint stay approximate.
    return jax.lax.stop_gradient((stations - model.s0) / model.speed)


class Trajectory(eqx.Module):
    """A simulated run: saved times, states and every derived quantity.

    Attributes:
        t: times [s], shape (n,).
        y: states, shape (n, 20) (plus 4 actuator states with a lagged controller), in the
            order of :data:`STATE_NAMES`.
        loads: :class:`Loads` with a leading time axis (forces, deflections, track inputs).
        lat_accel: body lateral acceleration in the track plane [m/s^2], +y (left) positive.
        speed: forward speed [m/s].
        direction: +1 if the main curve turns left, -1 right (names "inner"/"outer" by it).
        num_steps: accepted solver steps.
        active: whether a controller was used.
    """

    t: Any
    y: Any
    loads: Loads
    lat_accel: Any
    speed: Any
    direction: int = eqx.field(static=True, default=1)
    num_steps: Any = None
    active: bool = eqx.field(static=True, default=False)

    @property
    def s(self):
        """Station of the body C.G. [m]."""
        return self.loads.s

    def columns(self) -> dict[str, np.ndarray]:
        """Named time series with SI units in the names (the CSV's columns)."""
        from ._io import trajectory_columns

        return trajectory_columns(self)

    def summary(self, steady_fraction: float = 0.1) -> dict[str, Any]:
        """Peak and steady-curve value of each column (see :func:`jaxtrack.summarize`)."""
        from ._io import summarize

        return summarize(self, steady_fraction)


def main_curve_direction(track) -> int:
    """+1 if the largest curvature of ``track`` is a left curve, -1 if right (+1 if straight)."""
    s = np.linspace(0.0, float(track.length), 2001)
    k = np.asarray(jax.vmap(track.curvature)(jnp.asarray(s)))
    i = int(np.argmax(np.abs(k)))
    return -1 if k[i] < 0 else 1


def _check_speed(speed) -> float:
    try:
        v = float(speed)
    except Exception:
        raise ValueError(f"speed must be a number in m/s, got {speed!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"speed = {v} m/s must be positive and finite")
    return v


@eqx.filter_jit
def _simulate_jit(model, t1, n_save, settings, y0):
    sol = solve(model, t1, n_save, settings, y0)
    L, a = jax.vmap(outputs, in_axes=(0, 0, None))(sol.ts, sol.ys, model)
    return sol.ts, sol.ys, L, a, sol.result, sol.stats["num_accepted_steps"]


def simulate(vehicle, track, speed, *, controller=None, s0: float = 0.0, t1: float | None = None,
             dt_save: float = 0.01, settings: SolverSettings | None = None,
             y0=None) -> Trajectory:
    """Simulate the vehicle running along ``track`` at constant ``speed``.

    Args:
        vehicle: :class:`~jaxtrack.VehicleParams`.
        track: :class:`~jaxtrack.Track`.
        speed: forward speed v [m/s].
        controller: optional :class:`~jaxtrack.Controller` (active guidance).
        s0: station of the body C.G. at t = 0 [m].
        t1: duration [s]; default: until the C.G. reaches the end of the track.
        dt_save: interval between saved states [s].
        settings: :class:`SolverSettings` (solver and tolerances).
        y0: initial state; default: rest (the preloaded equilibrium on straight track).

    Returns:
        A :class:`Trajectory`.

    Raises:
        ValueError: bad arguments (named, with their unit).
        SimulationError: the solver failed or the state became non-finite; the message says
            what failed and at what time and station.
    """
    v = _check_speed(speed)
    settings = settings or SolverSettings()
    if t1 is None:
        t1 = (float(track.length) - s0) / v
    if not (t1 > 0 and math.isfinite(t1)):
        raise ValueError(f"t1 = {t1} s must be positive (track length {float(track.length)} m, "
                         f"s0 = {s0} m)")
    if not dt_save > 0:
        raise ValueError(f"dt_save = {dt_save} s must be positive")
    n_save = int(round(t1 / dt_save)) + 1
    model = Model(vehicle, track, jnp.asarray(v, float), jnp.asarray(s0, float), controller)
    if y0 is not None:
        y0 = jnp.asarray(y0, float)
        if y0.shape != (model.n_states,):
            raise ValueError(f"y0 must have shape ({model.n_states},), got {y0.shape}")
        bad = [STATE_NAMES[j] for j in np.flatnonzero(~np.isfinite(np.asarray(y0)))[:3]
               if j < N_STATES]
        if bad or not np.all(np.isfinite(np.asarray(y0))):
            raise ValueError(f"y0 has non-finite entries {bad} (m, m/s, rad, rad/s)")
    ts, ys, L, a, result, nsteps = _simulate_jit(model, jnp.asarray(t1, float), n_save,
                                                 settings, y0)
    _raise_on_failure(ts, ys, result, v, s0)
    return Trajectory(ts, ys, L, a, v, main_curve_direction(track), nsteps,
                      controller is not None)


def result_message(result) -> str:
    """The human-readable text of a diffrax result code."""
    text = str(result)
    return text.split("<", 1)[1].rstrip(">") if "<" in text else text


def _raise_on_failure(ts, ys, result, v, s0) -> None:
    ts, ys = np.asarray(ts), np.asarray(ys)
    finite = np.all(np.isfinite(ys), axis=1)
    good = np.flatnonzero(finite & np.isfinite(ts))
    if result != diffrax.RESULTS.successful:
        where = (f"after the last good saved state at t = {ts[good[-1]]:.4f} s "
                 f"(s = {s0 + v * ts[good[-1]]:.2f} m)" if good.size else "before t = 0 s")
        raise SimulationError(
            f"simulation failed {where}: {result_message(result)} Raise "
            "SolverSettings.max_steps if the run is merely long; a state that grows "
            "without bound means an unstable or unphysical parameter set")
    if not finite.all():
        i = int(np.argmax(~finite))
        bad = [STATE_NAMES[j] if j < N_STATES else f"actuator{j - N_STATES}"
               for j in np.flatnonzero(~np.isfinite(ys[i]))]
        raise SimulationError(f"non-finite state {bad[:3]} at t = {ts[i]:.4f} s "
                              f"(s = {s0 + v * ts[i]:.2f} m)")
