"""Running tires: slip angle, cornering force and self-aligning torque (eqs. (2)-(4)).

All quantities are per tire, in the track plane, in the moving track frame (x forward, y to
the left of the direction of travel). Signs and the curvature term are derived in
docs/model.md, section "Running tires"; they depart from the printed eq. (4) and the
aligning-torque sign of eq. (6).
"""

from __future__ import annotations

import jax.numpy as jnp


def slip_angle(phi_b, dy_b, dphi_b, x_t, speed, curvature):
    r"""Lateral slip angle of a running tire at longitudinal position ``x_t`` [rad].

    .. math:: \alpha = \phi_b - (\dot y_b + x_t(\dot\phi_b + v\kappa))/v

    Heading minus direction of motion. ``x_t (dphi_b + v kappa)`` uses the *absolute* yaw rate:
    the frame turns at ``v kappa``, which the printed eq. (4) omits (docs/model.md, D4). In
    track-relative coordinates the tire contact does not move with the cant, so eq. (4)'s
    ``h_c dtheta/dt`` term is absent here and its effect is carried by the ``h_c d2theta/dt2``
    inertia term of the body (docs/model.md, D5).

    Args:
        phi_b: body yaw relative to the track tangent [rad].
        dy_b: body lateral velocity relative to the track [m/s].
        dphi_b: body yaw rate relative to the track [rad/s].
        x_t: tire position ahead of the body C.G. [m] (+l_r front, -l_r rear).
        speed: forward speed v [m/s].
        curvature: track curvature kappa at the body [1/m].
    """
    return phi_b - (dy_b + x_t * (dphi_b + speed * curvature)) / speed


def cornering_force(alpha, K_alpha):
    """Lateral force of a running tire, eq. (2): ``F = K_alpha alpha`` [N], +y positive.

    A tire heading to the left of its motion (alpha > 0) is pushed to the left.
    """
    return K_alpha * alpha


def aligning_torque(alpha, K_alpha_p):
    """Self-aligning yaw torque of a running tire, eq. (3) with the physical sign [N m].

    ``M = -K_alpha' alpha``: the torque turns the tire towards its direction of motion, i.e.
    against alpha (the printed eq. (6) adds it with the opposite sign, docs/model.md, D6).
    """
    return -K_alpha_p * alpha


def running_tire_loads(phi_b, dy_b, dphi_b, speed, curvature, K_alpha, K_alpha_p, l_r):
    """Slip angles, forces and torques of the front and rear running-tire pairs.

    Returns:
        ``(alpha, force, torque)``, each of shape (2,) for (front, rear); ``force`` and
        ``torque`` are per tire (two tires per axle).
    """
    x_t = jnp.stack([l_r, -l_r])
    alpha = slip_angle(phi_b, dy_b, dphi_b, x_t, speed, curvature)
    return alpha, cornering_force(alpha, K_alpha), aligning_torque(alpha, K_alpha_p)
