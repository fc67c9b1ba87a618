"""A NumPy port of jaxtrack's passive vector field, for the scipy baseline of benchmarks/sweep.py.

What a user without jaxtrack would write: the same equations (jaxtrack/_dynamics.py, _guide.py,
_tires.py) and the same track evaluation (jaxtrack/_track.py: segments, cubic parabola,
moving-average smoothing), in plain NumPy, for one state vector at a time, to hand to
``scipy.integrate.solve_ivp``. tests/test_sweep.py checks it against ``jaxtrack.vector_field``
to 1e-10 at random states. Passive vehicle only (no controller).
"""

from __future__ import annotations

import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_ETA = 0.5 * (_GL_X + 1.0)
SIDE = np.array([1.0, -1.0, 1.0, -1.0])
END = np.array([1.0, 1.0, -1.0, -1.0])
TIRE_END = np.array([1.0, -1.0])


# 4-point Gauss-Legendre rule on [0, 1] (the chord-offset quadrature of _dynamics.rail_offset).
_Q_X = (1 + np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                      0.8611363115940526])) / 2
_Q_W = np.array([0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                 0.3478548451374538]) / 2


def _smooth_relu(x, width):
    """max(x, 0) with the corner rounded by a parabola over |x| < width/2 (_guide.py)."""
    h = width / 2
    return np.where(x <= -h, 0.0, np.where(x >= h, x, (x + h) ** 2 / (2 * width)))


def _smooth_step(x, width):
    u = np.clip(x / width + 0.5, 0.0, 1.0)
    return u * u * (3 - 2 * u)


class NumpyTrack:
    """Track inputs at a station, ported from :class:`jaxtrack.Track` (same leaves)."""

    def __init__(self, track):
        self.s_start = np.asarray(track.s_start, float)
        self.L = np.asarray(track.seg_length, float)
        self.k0 = np.asarray(track.curvature_start, float)
        self.k1 = np.asarray(track.curvature_end, float)
        self.th0 = np.asarray(track.cant_start, float)
        self.th1 = np.asarray(track.cant_end, float)
        self.X = np.asarray(track.cp_x_length, float)
        self.h = 0.5 * float(track.smoothing)
        self.kinds = tuple(track.kinds)
        self.n = len(self.kinds)
        self.bloss = np.array([k == "bloss" for k in self.kinds])
        self.cp = np.flatnonzero([k == "cubic_parabola" for k in self.kinds])
        self.first = np.arange(self.n) == 0
        self.last = np.arange(self.n) == self.n - 1

    def _raw(self, s):
        """As ``Track._raw`` for a 1-D array of stations ``s``."""
        L = self.L
        t = s[:, None] - self.s_start
        tc = np.clip(t, 0.0, L)
        u = tc / L
        b = self.bloss
        p = np.where(b, 3 * u**2 - 2 * u**3, u)
        P = np.where(b, u**3 - 0.5 * u**4, 0.5 * u**2)
        dp = np.where(b, 6 * u - 6 * u**2, 1.0)
        d2p = np.where(b, 6 - 12 * u, 0.0)

        def ramp(a, c):
            return L * (a * u + (c - a) * P), a + (c - a) * p, (c - a) * dp / L, \
                (c - a) * d2p / L**2

        psi, kap, dkap, _ = ramp(self.k0, self.k1)
        if self.cp.size:
            c = self.cp
            vals = _cubic_parabola(tc[:, c], L[c], self.k0[c], self.k1[c], self.X[c])
            psi, kap, dkap = psi.copy(), kap.copy(), dkap.copy()
            psi[:, c], kap[:, c], dkap[:, c] = vals
        big, th, dth, d2th = ramp(self.th0, self.th1)
        beyond = np.where(self.first, np.minimum(t - tc, 0.0), 0.0) + np.where(
            self.last, np.maximum(t - tc, 0.0), 0.0)
        inside = t == tc
        seg = np.clip(np.searchsorted(self.s_start, s, side="right") - 1, 0, self.n - 1)
        onehot = seg[:, None] == np.arange(self.n)

        def pick(q):
            return np.sum(np.where(onehot, q, 0.0), axis=-1)

        return (psi + kap * beyond, pick(kap), pick(np.where(inside, dkap, 0.0)),
                big + th * beyond, pick(th), pick(np.where(inside, dth, 0.0)),
                pick(np.where(inside, d2th, 0.0)))

    def inputs_many(self, s):
        """``(curvature, dcurvature_ds, cant, dcant_ds, d2cant_ds2)`` at stations ``s`` (1-D)."""
        h = self.h
        if h <= 0:
            _, kap, dkap, _, th, dth, d2th = self._raw(s)
            return kap, dkap, th, dth, d2th
        n = len(s)
        psi, kap, dkap, big, th, dth, d2th = self._raw(np.concatenate([s - h, s + h]))
        w = 2 * h
        return (np.sum(psi[n:] - psi[:n], axis=-1) / w, (kap[n:] - kap[:n]) / w,
                np.sum(big[n:] - big[:n], axis=-1) / w, (th[n:] - th[:n]) / w,
                (dth[n:] - dth[:n]) / w)

    def inputs(self, s: float):
        """The five track inputs at one station ``s`` [m]."""
        return tuple(q[0] for q in self.inputs_many(np.array([float(s)])))


def _arc_integral(xi, b):
    eta = 0.5 * xi[..., None] * (_GL_X + 1.0)
    return 0.5 * xi * np.sum(_GL_W * np.sqrt(1.0 + (b[..., None] * eta**2) ** 2), axis=-1)


def _cp_xi(tau, X, b):
    sigma = tau / X
    b2 = b * b
    xi = sigma * (1.0 - b2 * sigma**4 / 10.0 + 23.0 / 360.0 * b2**2 * sigma**8)
    for _ in range(3):
        xi = xi - (X * _arc_integral(xi, b) - tau) / (X * np.sqrt(1.0 + b2 * xi**4))
    return xi


def _cubic_parabola(t, L, ka, kb, X):
    dk = kb - ka
    b = 0.5 * X * dk
    entry = np.abs(ka) <= np.abs(kb)
    tau = np.where(entry, t, L - t)
    xi = _cp_xi(tau, X, np.broadcast_to(b, tau.shape))
    q = (b * xi**2) ** 2
    k_cp = dk * xi * (1.0 + q) ** -1.5
    dk_cp = dk * (1.0 - 5.0 * q) * (1.0 + q) ** -3.0 / X
    psi_cp = np.arctan(b * xi**2)
    heading = np.where(entry, ka * t + psi_cp, kb * t - np.arctan(b) + psi_cp)
    return heading, np.where(entry, ka + k_cp, kb - k_cp), dk_cp


class NumpyModel:
    """``f(t, y)`` of the passive vehicle at constant ``speed`` [m/s] from station ``s0`` [m]."""

    def __init__(self, vehicle, track, speed: float, s0: float = 0.0):
        self.p = {k: float(v) for k, v in vehicle.as_floats().items()}
        self.track = NumpyTrack(track)
        self.v = float(speed)
        self.s0 = float(s0)
        self.nfev = 0

    def __call__(self, t, x):
        self.nfev += 1
        p, v = self.p, self.v
        s = self.s0 + v * t
        x_i = END * p["l_x"]
        l_g, K_gw, cw = p["l_g"], p["K_gw"], p["contact_width"]
        x_t = x_i[:, None] + TIRE_END[None, :] * l_g
        xq = x_t[::2]  # (2, 2): front and rear tire stations (left and right share them)
        tau = xq[..., None] * _Q_X
        # One vectorised track evaluation: the C.G. and the 16 quadrature stations.
        kap_all, dkap_all, th_all, _, d2th_all = self.track.inputs_many(
            np.concatenate([[s], (s + tau).ravel()]))
        kap, dkap, th, d2th = kap_all[0], dkap_all[0], th_all[0], d2th_all[0]
        w = _Q_W * (1 - _Q_X)
        c = xq**2 * np.sum(w * kap_all[1:].reshape(tau.shape), -1)
        dc = v * xq**2 * np.sum(w * dkap_all[1:].reshape(tau.shape), -1)
        c, dc = np.repeat(c, 2, axis=0), np.repeat(dc, 2, axis=0)
        y_b, dy_b, phi_b, dphi_b = x[0], x[1], x[2], x[3]
        beams = x[4:20].reshape(4, 4)
        y_e, dy_e, phi_e, dphi_e = beams[:, 0], beams[:, 1], beams[:, 2], beams[:, 3]
        d = SIDE * (y_e - (y_b + x_i * phi_b))
        dd = SIDE * (dy_e - (dy_b + x_i * dphi_b))
        u, sw = -d, p["stop_width"]
        extra = _smooth_relu(u - p["u_stop"], sw) - _smooth_relu(-u - p["u_stop"], sw)
        F_s = p["F_p"] + p["K_g"] * u + (p["K_stop"] - p["K_g"]) * extra + p["C_g"] * (-dd)
        delta = p["F_p"] / (2 * K_gw) + SIDE[:, None] * (
            y_e[:, None] + TIRE_END * l_g * phi_e[:, None] - c)
        ddelta = SIDE[:, None] * (dy_e[:, None] + TIRE_END * l_g * dphi_e[:, None] - dc)
        elastic = K_gw * delta
        F_t = _smooth_relu(elastic + p["C_gw"] * ddelta * _smooth_step(elastic, cw), cw)
        x_r = np.array([p["l_r"], -p["l_r"]])
        alpha = phi_b - (dy_b + x_r * (dphi_b + v * kap)) / v
        F_y = p["K_alpha"] * alpha
        M_z = -p["K_alpha_p"] * alpha
        body_force = -np.sum(SIDE * F_s) + 2 * np.sum(F_y)
        body_moment = -np.sum(x_i * SIDE * F_s) + 2 * np.sum(x_r * F_y) + 2 * np.sum(M_z)
        beam_force = SIDE * F_s - SIDE * (F_t[:, 0] + F_t[:, 1])
        beam_moment = -SIDE * l_g * (F_t[:, 0] - F_t[:, 1]) - p["l_e"] * phi_e * F_s
        v2 = v * v
        a_frame = v2 * kap * np.cos(th) - p["g"] * np.sin(th)
        alpha_frame = v2 * dkap
        ddy_b = body_force / p["m_b"] - a_frame - p["h_c"] * v2 * d2th
        ddphi_b = body_moment / p["J_bz"] - alpha_frame
        ddy_e = beam_force / p["m_e"] - a_frame - alpha_frame * x_i
        ddphi_e = beam_moment / p["J_ez"] - alpha_frame
        out = np.empty(20)
        out[0], out[1], out[2], out[3] = dy_b, ddy_b, dphi_b, ddphi_b
        ob = out[4:].reshape(4, 4)
        ob[:, 0], ob[:, 1], ob[:, 2], ob[:, 3] = dy_e, ddy_e, dphi_e, ddphi_e
        return out

    def spring_forces(self, x):
        """Guide-spring forces [N] (4,) at state ``x`` (units FL, FR, RL, RR)."""
        p = self.p
        x_i = END * p["l_x"]
        beams = x[4:20].reshape(4, 4)
        d = SIDE * (beams[:, 0] - (x[0] + x_i * x[2]))
        dd = SIDE * (beams[:, 1] - (x[1] + x_i * x[3]))
        u, w = -d, p["stop_width"]
        extra = _smooth_relu(u - p["u_stop"], w) - _smooth_relu(-u - p["u_stop"], w)
        return p["F_p"] + p["K_g"] * u + (p["K_stop"] - p["K_g"]) * extra + p["C_g"] * (-dd)
