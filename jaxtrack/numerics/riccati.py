"""Continuous algebraic Riccati equation (CARE) and LQR in pure JAX, with implicit derivatives.

(One piece, ~450 lines: the solve, its implicit derivative and the checks that name a failure
share the scaling and the residual definitions; split, each part would re-derive them.)

Solves $A^\\top P + P A - P G P + Q = 0$, $G = B R^{-1} B^\\top$, for the stabilising $P$
(the one that makes $A - GP$ Hurwitz). Q may be any symmetric matrix, indefinite included: as
$G \\succeq 0$, a stabilising solution exists, and is then unique, iff (A, B) is stabilisable
and $H$ below has no eigenvalue on the imaginary axis (Zhou, Doyle & Glover, *Robust and Optimal
Control*, 1996, Thm. 13.7; conversely, a stabilising P makes $H$ similar to
$[[A - GP, -G], [0, -(A - GP)^\\top]]$). The sign function and the Newton–Kleinman steps need
only that. A positive semi-definite Q is what makes $x^\\top P x$ an LQR cost, so `lqr`, not
`care`, requires it.

This project's normal case is badly scaled: $R = 10^{-10} I$ and $B$ entries
$10^{-4}..4\\cdot10^{-2}$ make $G$ reach $\\sim 10^7$ against $Q \\sim 1$, and positions and
velocities of the 160 rad/s guide modes differ by two orders of magnitude. Hence:

1. **Symplectic balancing**: Osborne sweeps on $|H|$, $H = [[A, -G], [-Q, -A^\\top]]$ (as
   LAPACK's `gebal` inside SciPy's `solve_continuous_are`), projected onto a state scaling
   $x = T \\tilde x$, $T$ diagonal, times a scalar that equalises $\\|\\tilde G\\|$ and
   $\\|\\tilde Q\\|$. All factors are powers of two, so scaling is exact.
2. **Matrix sign function** of the balanced $H$: Newton's iteration with determinant scaling, in
   Byers' symmetric form on $W = JH$; then $[Z_{12}; Z_{22} + I] P = -[Z_{11} + I; Z_{21}]$,
   $Z = \\operatorname{sign} H$, by QR. Only LU, QR, Cholesky and `eigvalsh` are used, so the
   solve runs on CPU and GPU alike (`jax.scipy.linalg.schur`, which a Schur method needs, is
   CPU-only).
3. **Newton–Kleinman refinement on the residual** (defect correction):
   $A_c^\\top \\Delta + \\Delta A_c = -\\mathcal R(P)$, $A_c = A - GP$, while the residual halves.
   Accuracy is then set by how well the float64 residual is evaluated, not by the conditioning
   of the sign iteration; $PGP$ is formed as $Y^\\top Y$, $Y = F^\\top P$, $G = FF^\\top$, because
   $P(GP)$ loses up to $\\|P\\|^2\\|G\\| / \\|PGP\\| \\sim 10^8$ ulps here. The Lyapunov solves are
   Kronecker systems of size $n^2$ ($n \\le 24$: at most $576 \\times 576$) solved by LU;
   their $8 n^4$ bytes and $\\sim n^6$ flops limit `care` to `MAX_STATES` states.
4. **Closed-loop test**: $A_c$ is Hurwitz iff $A_c^\\top X + X A_c = -I$ has $X \\succ 0$
   (Lyapunov's theorem), with the same Kronecker solve. On the vehicle models the result is
   more accurate than SciPy's (relative residual ~1e-16 against ~1e-8).

Derivatives are implicit (`jax.custom_jvp`): differentiating the CARE gives one Lyapunov
equation in the closed-loop matrix,
$A_c^\\top dP + dP A_c + dA^\\top P + P dA - P\\,dG\\,P + dQ = 0$,
$dG = dB R^{-1} B^\\top + B R^{-1} dB^\\top - B R^{-1} dR R^{-1} B^\\top$,   (*)
solved with `jnp.linalg.solve` on the Kronecker system, which JAX transposes, so forward and
reverse mode work and no iteration is differentiated.

Failure discipline, never a silently wrong P: shape errors (and more than `MAX_STATES` states)
always raise; the value checks (finite entries, Q and R symmetric, R positive definite, and
for `lqr` Q positive semi-definite) are one function, which an eager call evaluates to raise
`RiccatiError` naming the argument and the problem, and which under `jit`/`vmap` runs on the
traced values: there an invalid input, like a failed solve, returns P filled with NaN, so one
bad system in a batch does not stop the others (an `equinox.error_if` halt would stop them).
"""

import numbers
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np

RESIDUAL_TOL = 1e-8
"""Largest relative residual (see `care_diagnostics`) of a P that `care` returns."""

MAX_STATES = 128
"""Most states `care` accepts: each Lyapunov solve is an $n^2 \\times n^2$ LU (2 GiB at 128)."""

_SIGN_MAXITER, _SIGN_TOL, _NEWTON_MAXITER, _BALANCE_SWEEPS = 100, 1e-12, 12, 12
# Input checks: symmetry and definiteness relative to the norm; after a failed solve, the PBH
# rank test and the imaginary-axis test use loose tolerances, because they only name the cause.
_SYM_RTOL, _PBH_TOL, _IMAG_TOL = 1e-10, 1e-8, 1e-6


class RiccatiError(ValueError):
    """Bad input to, or failed solution of, the continuous algebraic Riccati equation."""


class CareDiagnostics(NamedTuple):
    """Quality of a CARE solution, as JAX scalars (usable under `jit`).

    Attributes:
        relative_residual: $\\|\\mathcal R(P)\\|_F / (\\|A^\\top P\\|_F + \\|PA\\|_F + \\|PGP\\|_F +
            \\|Q\\|_F)$ with $\\mathcal R(P) = A^\\top P + PA - PGP + Q$.
        spectral_abscissa: largest real part of the eigenvalues of $A - GP$ (negative for a
            stabilising P), by `jnp.linalg.eigvals`: CPU and GPU in jax 0.10, not TPU.
    """

    relative_residual: jax.Array
    spectral_abscissa: jax.Array


def _sym(X):
    return 0.5 * (X + X.T)


def _gain_factor(B, R):
    """F with $FF^\\top = BR^{-1}B^\\top$; an R that is not positive definite gives NaN."""
    return jsl.solve_triangular(jnp.linalg.cholesky(R), B.T, lower=True).T


def _residual(A, F, Q, P):
    """Residual and relative residual of a symmetric P, so that $PA = (A^\\top P)^\\top$."""
    AtP, Y = A.T @ P, F.T @ P
    PGP = Y.T @ Y
    res = AtP + AtP.T - PGP + Q
    scale = 2 * jnp.linalg.norm(AtP) + jnp.linalg.norm(PGP) + jnp.linalg.norm(Q)
    return res, jnp.linalg.norm(res) / jnp.where(scale > 0, scale, 1.0)


def _lyap_matrix(Ac):
    """Kronecker matrix of $X \\mapsto A_c^\\top X + X A_c$ acting on row-major vec(X)."""
    eye = jnp.eye(Ac.shape[0], dtype=Ac.dtype)
    return jnp.kron(Ac.T, eye) + jnp.kron(eye, Ac.T)


def _balance(A, G, Q):
    """State scaling t (powers of two), $x = \\operatorname{diag}(t) \\tilde x$."""
    n = A.shape[0]
    M = jnp.abs(jnp.block([[A, -G], [-Q, -A.T]])) * (1.0 - jnp.eye(2 * n))
    M = jnp.where(jnp.isfinite(M), M, 0.0)

    def osborne_step(k, carry):  # column i times 2^f, row i over 2^f, equalising their norms
        M, e = carry
        i = k % (2 * n)
        c, r = jnp.linalg.norm(M[:, i]), jnp.linalg.norm(M[i, :])
        ok = (c > 0) & (r > 0)
        f = jnp.where(ok, jnp.round(0.5 * jnp.log2(jnp.where(ok, r / c, 1.0))), 0.0)
        return M.at[:, i].multiply(2.0**f).at[i, :].multiply(2.0**-f), e.at[i].add(f)

    _, e = jax.lax.fori_loop(0, _BALANCE_SWEEPS * 2 * n, osborne_step, (M, jnp.zeros(2 * n)))
    # Keep it symplectic, diag(T^-1, T), as SciPy does (Benner's projection).
    t = 2.0 ** jnp.round(0.5 * (e[:n] - e[n:]))
    nG, nQ = jnp.linalg.norm(G / t[:, None] / t), jnp.linalg.norm(Q * t[:, None] * t)
    ok = (nG > 0) & (nQ > 0)
    return t * 2.0 ** jnp.where(ok, jnp.round(0.25 * jnp.log2(jnp.where(ok, nG / nQ, 1.0))), 0.0)


def _sign_solve(A, G, Q):
    """P from the sign function of H, iterated on the symmetric $W = JH$, $J = [[0, I], [-I, 0]]$
    ($Z \\to (Z/c + cZ^{-1})/2$ becomes $W \\to (W/c + cJW^{-1}J)/2$)."""
    n = A.shape[0]

    def jxj(X):
        return jnp.block([[-X[n:, n:], X[n:, :n]], [X[:n, n:], -X[:n, :n]]])

    def body(state):
        W, k, _ = state
        lu, piv = jsl.lu_factor(W)
        c = jnp.exp(jnp.mean(jnp.log(jnp.abs(jnp.diag(lu)))))  # |det W|^(1/2n)
        Wn = _sym(0.5 * (W / c + c * jxj(jsl.lu_solve((lu, piv), jnp.eye(2 * n)))))
        return Wn, k + 1, jnp.linalg.norm(Wn - W, 1) / jnp.linalg.norm(Wn, 1)

    def cond(state):
        return (state[1] < _SIGN_MAXITER) & (state[2] > _SIGN_TOL)

    W0 = jnp.block([[-Q, -A.T], [-A, G]])
    W, _, _ = jax.lax.while_loop(cond, body, (W0, 0, jnp.array(jnp.inf)))
    # Z = sign H = -J W, and sign(H) [I; P] = -[I; P] on the stable invariant subspace.
    eye = jnp.eye(n)
    lhs = jnp.concatenate([-W[n:, n:], W[:n, n:] + eye])
    rhs = jnp.concatenate([W[n:, :n] - eye, -W[:n, :n]])
    q, r = jnp.linalg.qr(lhs)
    return _sym(jsl.solve_triangular(r, q.T @ rhs))


def _newton(A, F, Q, P):
    """Newton–Kleinman steps on the residual, while it at least halves (quadratic convergence
    ends there, at rounding level); a step that does not lower it, or is NaN, is not taken."""
    n = A.shape[0]

    def body(state):
        P, rel, k, _ = state
        res = _residual(A, F, Q, P)[0]
        D = jnp.linalg.solve(_lyap_matrix(A - F @ (F.T @ P)), -res.reshape(-1))
        Pn = _sym(P + D.reshape(n, n))
        reln = _residual(A, F, Q, Pn)[1]
        better = reln < rel
        return jnp.where(better, Pn, P), jnp.where(better, reln, rel), k + 1, reln < 0.5 * rel

    def cond(state):
        return (state[2] < _NEWTON_MAXITER) & state[3]

    rel0 = _residual(A, F, Q, P)[1]
    rel0 = jnp.where(jnp.isnan(rel0), jnp.inf, rel0)
    return jax.lax.while_loop(cond, body, (P, rel0, 0, jnp.array(True)))[0]


@jax.jit
def _solve(A, B, Q, R):
    """Unchecked solve: P, its relative residual, whether A_c is Hurwitz, the state scaling t.
    Q and R enter through their symmetric parts (the symmetrisation is exact on symmetric ones,
    and here rather than eagerly in `care`, so that a new shape compiles one program)."""
    n = A.shape[0]
    Q, R = _sym(Q), _sym(R)
    F = _gain_factor(B, R)
    t = _balance(A, F @ F.T, Q)
    As, Fs, Qs = A * t / t[:, None], F / t[:, None], Q * t[:, None] * t
    Ps = _newton(As, Fs, Qs, _sign_solve(As, Fs @ Fs.T, Qs))
    P = Ps / t[:, None] / t
    X = jnp.linalg.solve(_lyap_matrix(As - Fs @ (Fs.T @ Ps)), -jnp.eye(n).reshape(-1))
    hurwitz = jnp.all(jnp.isfinite(X)) & (jnp.linalg.eigvalsh(_sym(X.reshape(n, n)))[0] > 0)
    return P, _residual(A, F, Q, P)[1], hurwitz, t


@jax.custom_jvp
def _care(A, B, Q, R, valid):
    """P, NaN where the inputs are not `valid` or the solve failed, and the scaling t (piecewise
    constant: zero derivative). NaN P makes the derivatives NaN too."""
    P, rel, hurwitz, t = _solve(A, B, Q, R)
    ok = valid & hurwitz & (rel <= RESIDUAL_TOL) & jnp.all(jnp.isfinite(P))
    return jnp.where(ok, P, jnp.nan), t


@_care.defjvp
def _care_jvp(primals, tangents):
    (A, B, Q, R, valid), (dA, dB, dQ, dR, _) = primals, tangents
    P, t = _care(A, B, Q, R, valid)  # through _care, so higher derivatives stay implicit too
    K = jnp.linalg.solve(R, B.T @ P)
    # Eq. (*) with P dG P expanded through K = R^-1 B^T P, solved in the balanced coordinates.
    PdBK = P @ dB @ K
    C = dA.T @ P + P @ dA - PdBK - PdBK.T + K.T @ dR @ K + dQ
    Acs, Cs = (A - B @ K) * t / t[:, None], C * t[:, None] * t
    dPs = jnp.linalg.solve(_lyap_matrix(Acs), -Cs.reshape(-1)).reshape(C.shape)
    return (P, t), (_sym(dPs / t[:, None] / t), jnp.zeros_like(t))


def _check_shapes(A, B, Q, R) -> None:
    """Static checks, so they raise under `jit` too."""
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise RiccatiError(f"A must be a non-empty square matrix of shape (n, n); got {A.shape}")
    n = A.shape[0]
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise RiccatiError(f"B must have shape (n, m) = ({n}, m) with m >= 1; got {B.shape}")
    m = B.shape[1]
    if Q.shape != (n, n):
        raise RiccatiError(f"Q must have shape (n, n) = ({n}, {n}); got {Q.shape}")
    if R.shape != (m, m):
        raise RiccatiError(f"R must have shape (m, m) = ({m}, {m}); got {R.shape}")


def _check_size(n: int) -> None:
    """Static, like the shape checks: an n^2 x n^2 Kronecker LU beyond this does not fit."""
    if n > MAX_STATES:
        raise RiccatiError(
            f"A has n = {n} states; care supports at most MAX_STATES = {MAX_STATES}: each "
            f"Lyapunov solve is an n^2 x n^2 LU ({8 * n**4 / 2**30:.3g} GiB at n = {n}, ~n^6 "
            f"flops)"
        )


def _input_stats(A, B, Q, R):
    """What the value checks look at: whether A, B, Q, R are finite, the relative asymmetry of
    Q and R, and the eigenvalues of their symmetric parts (of zeros where not finite)."""
    A, B, Q, R = (jax.lax.stop_gradient(x) for x in (A, B, Q, R))
    finite = jnp.stack([jnp.all(jnp.isfinite(x)) for x in (A, B, Q, R)])
    asym, eigs = [], []
    for x in (Q, R):
        x = jnp.where(jnp.isfinite(x), x, 0.0)
        norm = jnp.maximum(jnp.linalg.norm(x), np.finfo(float).tiny)
        asym.append(jnp.linalg.norm(x - x.T) / norm)
        eigs.append(jnp.linalg.eigvalsh(_sym(x)))
    return finite, jnp.stack(asym), *eigs


_input_stats_jit = jax.jit(_input_stats)


def _input_checks(stats, q_psd: bool) -> list:
    """The value checks, in the order an eager call reports them, for eager and traced calls.

    Args:
        stats: `_input_stats`, NumPy values (eager) or JAX arrays (traced).
        q_psd: also require Q positive semi-definite (`lqr`).

    Returns:
        A list of (passed, message): `passed` a boolean scalar, `message()` the error text,
        to be called only on concrete values.
    """
    finite, asym, wQ, wR = stats
    checks = [
        (finite[k], lambda name=name: f"{name} has non-finite entries (NaN or inf)")
        for k, name in enumerate("ABQR")
    ]
    for k, name, w in ((0, "Q", wQ), (1, "R", wR)):
        checks.append(
            (
                asym[k] <= _SYM_RTOL,
                lambda name=name, a=asym[k]: (
                    f"{name} must be symmetric; ||{name} - {name}^T||/||{name}|| = {float(a):.3g}"
                ),
            )
        )
        if name == "Q" and not q_psd:
            continue
        wmax = abs(w).max()  # NumPy (eager) or JAX (traced) alike
        if name == "Q":
            passed = w[0] >= -_SYM_RTOL * wmax
            what = "Q must be positive semi-definite for LQR design (lqr; care accepts any "
            what += "symmetric Q)"
        else:
            passed = w[0] > len(w) * np.finfo(float).eps * wmax
            what = "R must be positive definite"
        checks.append(
            (
                passed,
                lambda what=what, w=w: (
                    f"{what}; its eigenvalues span [{float(w[0]):.3g}, {float(w[-1]):.3g}]"
                ),
            )
        )
    return checks


def _raise_failure(A, B, Q, R, rel, hurwitz, t) -> None:
    """Name the cause of a failed eager solve: stabilisability, then the Hamiltonian spectrum.
    These tests run after the failure, so no solvable problem is refused by their tolerances."""
    As, Bs, Qs = A * t / t[:, None], B / t[:, None], Q * t[:, None] * t
    # PBH on the balanced (similar) system, B's columns normalised: neither changes the rank.
    Bs = Bs * np.linalg.norm(As) / np.maximum(np.linalg.norm(Bs, axis=0), np.finfo(float).tiny)
    scale = np.linalg.norm(np.hstack([As, Bs]), 2)
    for lam in np.linalg.eigvals(As):
        if lam.real >= -_PBH_TOL * scale:
            smin = np.linalg.svd(np.hstack([As - lam * np.eye(len(As)), Bs]), compute_uv=False)
            if smin[-1] < _PBH_TOL * scale:
                raise RiccatiError(
                    f"(A, B) is not stabilisable: the eigenvalue {lam:.6g} of A (Re >= 0) is "
                    f"uncontrollable (PBH test, relative singular value {smin[-1] / scale:.2g})"
                )
    Fs = np.linalg.solve(np.linalg.cholesky(R), B.T).T / t[:, None]
    lam = np.linalg.eigvals(np.block([[As, -Fs @ Fs.T], [-Qs, -As.T]]))
    gap = np.min(np.abs(lam.real)) / max(np.max(np.abs(lam)), np.finfo(float).tiny)
    if gap < _IMAG_TOL:
        raise RiccatiError(
            f"the Hamiltonian matrix has eigenvalues on (or numerically at) the imaginary axis "
            f"(min |Re| / max |lambda| = {gap:.2g}): no stabilising solution exists (for a PSD Q "
            f"typically a mode of A on the imaginary axis that Q does not see: not detectable)"
        )
    raise RiccatiError(
        f"the CARE solve failed: relative residual {rel:.3g} (limit {RESIDUAL_TOL:g}), closed "
        f"loop {'Hurwitz' if hurwitz else 'not Hurwitz'}; the problem is too ill-conditioned"
    )


def _check_types(func: str, A, B, Q, R) -> None:
    """A TypeError naming the argument for anything but an array or a number."""
    for name, x in zip("ABQR", (A, B, Q, R), strict=True):
        if isinstance(x, np.ndarray | jax.Array | numbers.Real | list | tuple) \
                and not isinstance(x, bool | str):
            continue
        hint = ("; for a model use jaxtrack.lqr_gain(ss, Q, R), or pass ss.A and ss.B"
                if hasattr(x, "A") and hasattr(x, "B") else "")
        raise TypeError(f"{func}: {name} must be an array (A (n, n), B (n, m), Q (n, n), "
                        f"R (m, m)), got {type(x).__name__}{hint}")


def _checked_care(A, B, Q, R, q_psd: bool) -> jax.Array:
    """`care`, with Q also required positive semi-definite if `q_psd`."""
    _check_types("lqr" if q_psd else "care", A, B, Q, R)
    A, B, Q, R = (jnp.asarray(x, dtype=jnp.float64) for x in (A, B, Q, R))
    _check_shapes(A, B, Q, R)
    _check_size(A.shape[0])
    if any(isinstance(x, jax.core.Tracer) for x in (A, B, Q, R)):
        checks = _input_checks(_input_stats(A, B, Q, R), q_psd)
        valid = jnp.all(jnp.stack([passed for passed, _ in checks]))
        return _care(A, B, _sym(Q), _sym(R), valid)[0]
    for passed, message in _input_checks(jax.device_get(_input_stats_jit(A, B, Q, R)), q_psd):
        if not passed:
            raise RiccatiError(message())
    P, rel, hurwitz, t = _solve(A, B, Q, R)
    if not (hurwitz and rel <= RESIDUAL_TOL and np.all(np.isfinite(P))):
        A, B, Q, R = (np.asarray(x) for x in (A, B, Q, R))
        _raise_failure(A, B, (Q + Q.T) / 2, (R + R.T) / 2, float(rel), bool(hurwitz), np.asarray(t))
    return P


def care(A: jax.Array, B: jax.Array, Q: jax.Array, R: jax.Array) -> jax.Array:
    """Stabilising solution of $A^\\top P + P A - P B R^{-1} B^\\top P + Q = 0$.

    Balanced sign function plus Newton–Kleinman refinement (module docstring). Works under
    `jax.jit` and `jax.vmap`, and is differentiable in forward and reverse mode in all four
    arguments by implicit differentiation (one $n^2 \\times n^2$ Lyapunov solve). Q and R enter
    through their symmetric parts, so their derivatives are symmetric.

    Any symmetric Q is accepted, indefinite ones included: the stabilising solution exists iff
    (A, B) is stabilisable and the Hamiltonian has no imaginary-axis eigenvalue (module
    docstring); P is then symmetric but, for an indefinite Q, not necessarily PSD.

    Never a silently wrong P: an eager call raises on any invalid input or failure. Under
    `jit`/`vmap` the same value checks run on the traced values (the shape checks, static,
    still raise), and an input an eager call refuses, or a failed solve (non-finite P,
    relative residual above `RESIDUAL_TOL`, closed loop not Hurwitz), returns P filled with
    NaN, for that batch member only. `care_diagnostics` gives the residual and closed-loop
    abscissa.

    Args:
        A: state matrix, shape (n, n), n <= `MAX_STATES`.
        B: input matrix, shape (n, m).
        Q: state weight, symmetric (to a relative 1e-10), of any inertia, shape (n, n).
        R: input weight, symmetric positive definite, shape (m, m).

    Returns:
        P, symmetric, shape (n, n), float64.

    Raises:
        RiccatiError: a `ValueError`; for wrong shapes or more than `MAX_STATES` states
            always, and in an eager call also for non-finite entries, Q not symmetric, R not
            symmetric positive definite, (A, B) not stabilisable, Hamiltonian eigenvalues on
            the imaginary axis, or a solve with relative residual above `RESIDUAL_TOL` or a
            closed loop that is not Hurwitz.
    """
    return _checked_care(A, B, Q, R, q_psd=False)


def lqr(
    A: jax.Array, B: jax.Array, Q: jax.Array, R: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Continuous-time LQR, like python-control's `lqr` (without the cross weight N).

    Unlike `care`, requires Q positive semi-definite (eigenvalues >= -1e-10 times the largest
    in magnitude): in the cost $\\int x^\\top Q x + u^\\top R u\\,dt$ a negative direction of Q
    rewards deviation, which in a design is almost always a mistake in the weights. The
    stabilising solution may exist all the same; `care` computes it.

    Args:
        A: state matrix, shape (n, n), n <= `MAX_STATES`.
        B: input matrix, shape (n, m).
        Q: state weight, symmetric positive semi-definite, shape (n, n).
        R: input weight, symmetric positive definite, shape (m, m).

    Returns:
        (K, P, E): the gain $K = R^{-1} B^\\top P$, shape (m, n), for $u = -Kx$; the CARE
        solution P, shape (n, n); the closed-loop eigenvalues E of $A - BK$, shape (n,),
        complex, by `jnp.linalg.eigvals`, which in jax 0.10 runs on CPU and on GPU (cuSOLVER, or
        LAPACK on the host) but not on TPU. Under `jit`/`vmap` an invalid input (an indefinite
        Q included) or a failed solve makes all three NaN.

    Raises:
        RiccatiError: as `care`, and in an eager call also for Q not positive semi-definite.
    """
    P = _checked_care(A, B, Q, R, q_psd=True)
    A, B, R = (jnp.asarray(x, dtype=jnp.float64) for x in (A, B, R))
    K = jnp.linalg.solve(_sym(R), B.T @ P)
    return K, P, jnp.linalg.eigvals(A - B @ K)


def care_diagnostics(
    A: jax.Array, B: jax.Array, Q: jax.Array, R: jax.Array, P: jax.Array
) -> CareDiagnostics:
    """Relative residual and closed-loop spectral abscissa of a candidate P; works under `jit`.

    Args:
        A: state matrix, shape (n, n).
        B: input matrix, shape (n, m).
        Q: state weight, shape (n, n).
        R: input weight, symmetric positive definite, shape (m, m).
        P: candidate solution, shape (n, n).

    Returns:
        A `CareDiagnostics`. A P returned by `care` has `relative_residual <= RESIDUAL_TOL` and
        `spectral_abscissa < 0`, unless it is NaN.

    Raises:
        RiccatiError: for wrong shapes.
    """
    A, B, Q, R, P = (jnp.asarray(x, dtype=jnp.float64) for x in (A, B, Q, R, P))
    _check_shapes(A, B, Q, R)
    if P.shape != A.shape:
        raise RiccatiError(f"P must have shape (n, n) = {A.shape}; got {P.shape}")
    F = _gain_factor(B, _sym(R))
    Y = F.T @ P  # PGP as Y^T Y, see the module docstring
    AtP, PA, PGP = A.T @ P, P @ A, Y.T @ Y
    norms = jnp.linalg.norm(AtP) + jnp.linalg.norm(PA) + jnp.linalg.norm(PGP) + jnp.linalg.norm(Q)
    rel = jnp.linalg.norm(AtP + PA - PGP + Q) / norms
    return CareDiagnostics(rel, jnp.max(jnp.linalg.eigvals(A - F @ Y).real))
