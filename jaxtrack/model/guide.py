"""Guide units: the preloaded piecewise-linear guide spring and the unilateral guiding tires.

Sign convention (docs/model.md, "Guide units"): for unit i on side sigma_i (+1 left, -1 right),
forces are *compressive positive* and act outward on the balance beam, inward on the body.
"""

from __future__ import annotations

import jax.numpy as jnp


def smooth_relu(x, width):
    """max(x, 0) with its corner rounded by a parabola over ``|x| < width/2`` (C1).

    Exactly 0 for ``x <= -width/2`` and exactly ``x`` for ``x >= width/2``, so a tire out of
    contact carries exactly no force and the linear range of a spring is exactly linear.
    """
    h = width / 2
    inner = (x + h) ** 2 / (2 * width)
    return jnp.where(x <= -h, 0.0, jnp.where(x >= h, x, inner))


def smooth_step(x, width):
    """The matching C1 step: 0 below ``-width/2``, 1 above ``width/2``, cubic in between."""
    u = jnp.clip(x / width + 0.5, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def spring_force(compression, compression_rate, F_p, K_g, C_g, u_stop, K_stop, stop_width):
    """Guide-spring force [N] (compressive positive) from the change of compression [m].

    ``F = F_p + K_g u + (K_stop - K_g)(r(u - u_stop) - r(-u - u_stop)) + C_g du/dt``: linear
    with slope ``K_g`` within +-u_stop of the preloaded position, slope ``K_stop`` beyond
    (the stop), corners rounded over ``stop_width`` (assumed characteristic, docs/model.md).
    """
    u = compression
    extra = smooth_relu(u - u_stop, stop_width) - smooth_relu(-u - u_stop, stop_width)
    return F_p + K_g * u + (K_stop - K_g) * extra + C_g * compression_rate


def guiding_tire_force(deflection, deflection_rate, K_gw, C_gw, width):
    """Radial force of a guiding tire [N], eq. (1) made unilateral.

    ``F = r(K delta + C d(delta)/dt * s(K delta))`` with ``r`` the rounded max(., 0) and ``s``
    the matching step (both over ``width`` newtons): no force without contact (delta < 0),
    no damping force before contact, never a pull. The
    preload is *not* added as in the printed eq. (1): it is in ``delta``, which includes the
    static deflection ``F_p / (2 K_gw)`` of each of the two tires (docs/model.md, D1).
    """
    elastic = K_gw * deflection
    return smooth_relu(elastic + C_gw * deflection_rate * smooth_step(elastic, width), width)


__all__ = ["smooth_relu", "spring_force", "guiding_tire_force"]
