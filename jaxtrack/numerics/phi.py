r"""The matrix phi-functions of exponential integrators, device-portable and differentiable.

:math:`\varphi_0(X) = e^X`, :math:`\varphi_k(X) = \sum_{m \ge 0} X^m / (m + k)!`, so that
:math:`\int_0^h e^{(h-s)A} s^{k-1}/(k-1)!\,ds = h^k \varphi_k(hA)`: the exact response of
:math:`\dot y = A y + g(t)` to polynomial forcing.

Method: scaling and squaring for all :math:`\varphi_k` at once (Skaflestad and Wright, "The
scaling and squaring method for matrix functions related to the exponential", Appl. Numer.
Math. 59 (2009)). The matrix is first balanced by a diagonal similarity of powers of two (exact
in floating point), scaled by :math:`2^{-s}` to norm <= 1/2, the Taylor series of degree 13 is
summed (truncation below 1e-16 relative), and the doubling formula

.. math:: \varphi_k(2X) = 2^{-k}\Big[\varphi_0(X)\varphi_k(X) + \sum_{j=1}^{k}
          \frac{\varphi_j(X)}{(k-j)!}\Big]

is applied ``s`` times. ``s`` is computed per matrix and applied by masking a fixed number of
squarings (``max_squarings``, static), so the function is one shape-stable program under
``jit``/``vmap`` and reverse-mode differentiable; a matrix that needs more squarings is
reported (``ok`` False), never silently inaccurate.

Only matrix products, sums and a norm are used: no eigendecomposition (which would be
CPU-only in JAX and not differentiable at the repeated eigenvalues of the vehicle's four
identical guide units), no Schur form.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

_DEGREE = 13
_THETA = 0.5  # scaled norm bound; 0.5^14/14! = 7e-16


def balance(X, sweeps: int = 4):
    """Diagonal power-of-two balancing: ``(Xb, d)`` with ``Xb = diag(1/d) X diag(d)``.

    Parlett-Reinsch sweeps (one index at a time, as LAPACK's gebal) equalising the
    off-diagonal 1-norms of each row and column; powers of two keep it exact. It only serves to
    bring the norm near the spectral radius, i.e. to cut the squarings.
    """
    n = X.shape[-1]
    off = 1.0 - jnp.eye(n, dtype=X.dtype)

    def one(k, carry):
        Xb, d = carry
        i = k % n
        c = jnp.sum(jnp.abs(Xb[..., :, i]) * off[:, i], axis=-1)
        r = jnp.sum(jnp.abs(Xb[..., i, :]) * off[i, :], axis=-1)
        ok = (c > 0) & (r > 0)
        f = jnp.where(ok, jnp.exp2(jnp.round(0.5 * jnp.log2(jnp.where(ok, r / c, 1.0)))), 1.0)
        scale = jnp.where(jnp.arange(n) == i, f[..., None], 1.0)  # (..., n): f at i, else 1
        return Xb * scale[..., None, :] / scale[..., :, None], d * scale

    return jax.lax.fori_loop(0, sweeps * n, one, (X, jnp.ones(X.shape[:-1], X.dtype)))


def phi_functions(X, k_max: int, max_squarings: int = 10, ladder: int = 0):
    r"""``([phi_0(X), ..., phi_kmax(X)], ok)`` for a square matrix ``X`` (leading batch axes ok).

    Args:
        X: (..., n, n) matrix, e.g. ``h A``.
        k_max: highest index (static).
        max_squarings: squarings available (static): ``X`` may have a balanced 1-norm up to
            ``0.5 * 2**max_squarings``.
        ladder: also return ``phi_k(X / 2**j)`` for ``j = 1 .. ladder`` (static), which the
            squaring passes through (at least ``ladder`` squarings are then taken).

    Returns:
        ``(phis, ok)`` or, with ``ladder``, ``(phis, rungs, ok)``: ``phis`` a list of
        ``k_max + 1`` arrays of the shape of ``X``; ``rungs`` a list of ``k_max + 1`` arrays of
        shape ``(ladder, ...) + X.shape`` with ``rungs[k][j - 1] = phi_k(X / 2**j)``; ``ok``
        False where ``X`` needed more squarings than ``max_squarings`` or is not finite.
    """
    n = X.shape[-1]
    eye = jnp.eye(n, dtype=X.dtype)
    Xb, d = balance(X)
    norm = jnp.max(jnp.sum(jnp.abs(Xb), axis=-2), axis=-1)
    need = jnp.maximum(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / _THETA)), ladder)
    s = jnp.clip(need, 0, max_squarings)
    ok = jnp.isfinite(norm) & (need <= max_squarings)
    Z = Xb * jnp.exp2(-s)[..., None, None]
    # The loops below are lax.scans and the sums contractions with constant coefficients, so
    # the compiled program holds one matrix product per stage, not one per power or per k.
    # Powers Z^0..Z^D, then phi_k(Z) = sum_m Z^m / (m + k)!: (k_max + 1, ..., n, n).
    _, powers = jax.lax.scan(lambda P, _: (P @ Z, P), jnp.broadcast_to(eye, Z.shape), None,
                             length=_DEGREE + 1)
    taylor = np.array([[1.0 / math.factorial(m + k) for m in range(_DEGREE + 1)]
                       for k in range(k_max + 1)])
    phis = jnp.tensordot(taylor, powers, axes=1)
    # Doubling: phi_k(2Z) = 2^-k [phi_0 phi_k + sum_{j=1}^k phi_j / (k - j)!].
    tri = np.array([[1.0 / math.factorial(k - j) if 1 <= j <= k else 0.0
                     for j in range(k_max + 1)] for k in range(k_max + 1)])
    halves = (2.0 ** -np.arange(k_max + 1)).reshape((k_max + 1,) + (1,) * Z.ndim)

    def square(phis, i):
        new = (phis[0] @ phis + jnp.tensordot(tri, phis, axes=1)) * halves
        keep = (i < s)[..., None, None]
        return jnp.where(keep, new, phis), (phis if ladder else None)

    phis, before = jax.lax.scan(square, phis, jnp.arange(max_squarings))
    # undo the balancing: phi(X) = diag(d) phi(Xb) diag(1/d)
    scale = d[..., :, None] / d[..., None, :]
    phis = phis * scale
    if not ladder:
        return list(phis), ok
    # before[i] holds the phis after i squarings, i.e. at X / 2**(s - i): rung j is i = s - j,
    # (ladder, k_max + 1, ..., n, n) gathered at once.
    idx = jnp.clip(s.astype(int)[None] - jnp.arange(1, ladder + 1).reshape(
        (ladder,) + (1,) * s.ndim), 0, max_squarings - 1)  # (ladder, ...)
    stack = jnp.moveaxis(before, 0, -3)  # (k_max + 1, ..., max_squarings, n, n)
    sel = jnp.take_along_axis(stack, jnp.moveaxis(idx, 0, -1)[None, ..., None, None], axis=-3)
    rungs = jnp.moveaxis(sel, -3, 1) * scale  # (k_max + 1, ladder, ..., n, n)
    return list(phis), list(rungs), ok
