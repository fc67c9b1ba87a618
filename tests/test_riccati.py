"""Tests of jaxtrack.numerics.riccati: SciPy reference, derivatives, batching, failures."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl

from jaxtrack.numerics.riccati import MAX_STATES, RiccatiError, care, care_diagnostics, lqr

# ---------------------------------------------------------------------------------------------
# Test systems


def _random_system(seed: int, n: int, m: int, bad: bool = False):
    """Random (generically controllable) system; `bad`: R = 1e-10 I and |B| in 1e-4..1e-2."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((n, n))
    Q, R = C @ C.T / n, np.eye(m)
    if bad:
        B = rng.uniform(1e-4, 1e-2, (n, m)) * rng.choice([-1.0, 1.0], (n, m))
        R = 1e-10 * np.eye(m)
    return A, B, Q, R


def _first_order(M, K, C, Bf):
    """x = [q_1, q_1', q_2, q_2', ...] ([pos, vel] pairs) for M q'' + C q' + K q = Bf u."""
    nd = M.shape[0]
    Minv = np.linalg.inv(M)
    A, B = np.zeros((2 * nd, 2 * nd)), np.zeros((2 * nd, Bf.shape[1]))
    A[0::2, 1::2] = np.eye(nd)
    A[1::2, 0::2], A[1::2, 1::2], B[1::2] = -Minv @ K, -Minv @ C, Minv @ Bf
    return A, B


def _vehicle20():
    """Mass-spring-damper stand-in for the vehicle: body lateral y (6600 kg) and yaw (30500 kg
    m^2), four 25 kg guide masses u_j joined to the body point y + l_j psi (2e5 N/m, 5e3 N s/m)
    and to ground (6.4e5 N/m, 1.28e4 N s/m, acting on u_j + a th_j), four 2.6 kg m^2 rotations
    th_j (1e5 N m/rad, 2e3 N m s/rad); inputs: forces between the body and each guide mass."""
    lever, a = [5.0, 3.6, -3.6, -5.0], 0.12
    M = np.diag([6600.0, 30500.0] + [25.0] * 4 + [2.6] * 4)
    K, C, Bf = np.zeros((10, 10)), np.zeros((10, 10)), np.zeros((10, 4))
    for j, l in enumerate(lever):
        coupling, ground, rot = np.zeros(10), np.zeros(10), np.zeros(10)
        coupling[[2 + j, 0, 1]] = [1.0, -1.0, -l]
        ground[[2 + j, 6 + j]] = [1.0, a]
        rot[6 + j] = 1.0
        for v, k, c in ((coupling, 2e5, 5e3), (ground, 6.4e5, 1.28e4), (rot, 1e5, 2e3)):
            K, C = K + k * np.outer(v, v), C + c * np.outer(v, v)
        Bf[:, j] = coupling
    A, B = _first_order(M, K, C, Bf)
    return A, B, np.eye(20), 1e-10 * np.eye(4)


def _vehicle4():
    """Body only ([y, y', psi, psi']), guide springs in series with the ground springs, two
    inputs (front and rear)."""
    M, K, C, Bf = np.diag([6600.0, 30500.0]), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2))
    k_series = 2 / (1 / 2e5 + 1 / 6.4e5)  # two units per end
    for j, l in enumerate([5.0, -5.0]):
        v = np.array([1.0, l])
        K, C, Bf[:, j] = K + k_series * np.outer(v, v), C + 1e4 * np.outer(v, v), v
    A, B = _first_order(M, K, C, Bf)
    return A, B, np.eye(4), 1e-10 * np.eye(2)


def _rescaled(system, exponents):
    """Same system in states x = T x_new, T = diag(10**exponents): widely different scales."""
    A, B, Q, R = system
    t = 10.0 ** np.asarray(exponents)
    return A * t[None, :] / t[:, None], B / t[:, None], Q * t[:, None] * t[None, :], R


CASES = {
    **{
        f"random{n}": (lambda n=n, m=m: _random_system(n, n, m))
        for n, m in [(1, 1), (2, 1), (4, 2), (8, 2), (20, 4)]
    },
    **{
        f"badly_scaled{n}": (lambda n=n, m=m: _random_system(100 + n, n, m, bad=True))
        for n, m in [(1, 1), (2, 1), (4, 2), (8, 2), (20, 4)]
    },
    "state_scales8": lambda: _rescaled(_random_system(7, 8, 2), np.linspace(-3, 3, 8)),
    "vehicle4": _vehicle4,
    "vehicle20": _vehicle20,
    "vehicle20_state_scales": lambda: _rescaled(
        _vehicle20(), np.random.default_rng(3).uniform(-2, 2, 20)
    ),
}


# ---------------------------------------------------------------------------------------------
# Independent NumPy/SciPy helpers


def _rel_residual(A, B, Q, R, P):
    """Relative residual in float64 with P G P = Y^T Y, Y = (B L^-T)^T P, R = L L^T: forming G
    explicitly would lose up to 1e8 * eps to rounding on the cheap-control cases."""
    F = np.linalg.solve(np.linalg.cholesky(R), B.T).T
    Y = F.T @ P
    res = A.T @ P + P @ A - Y.T @ Y + Q
    scale = 2 * np.linalg.norm(A.T @ P) + np.linalg.norm(Y.T @ Y) + np.linalg.norm(Q)
    return np.linalg.norm(res) / scale


def _refined(A, B, Q, R, P, steps=3):
    """SciPy's P after Newton steps on the residual with SciPy's Bartels-Stewart Lyapunov solver:
    an independent reference as accurate as float64 allows."""
    F = np.linalg.solve(np.linalg.cholesky(R), B.T).T
    best = P
    for _ in range(steps):
        Y = F.T @ P
        res = A.T @ P + P @ A - Y.T @ Y + Q
        P = P + sl.solve_continuous_lyapunov((A - F @ Y).T, -res)
        P = (P + P.T) / 2
        if _rel_residual(A, B, Q, R, P) < _rel_residual(A, B, Q, R, best):
            best = P
    return best


def _rel_diff(X, Y):
    return np.linalg.norm(X - Y) / np.linalg.norm(Y)


# ---------------------------------------------------------------------------------------------
# Accuracy


@pytest.mark.parametrize("name", list(CASES))
def test_care_matches_scipy(name):
    A, B, Q, R = CASES[name]()
    P = np.asarray(care(A, B, Q, R))
    P_scipy = sl.solve_continuous_are(A, B, Q, R)
    res, res_scipy = _rel_residual(A, B, Q, R, P), _rel_residual(A, B, Q, R, P_scipy)
    np.testing.assert_array_equal(P, P.T)
    assert res < 1e-12
    if res_scipy < 1e-9:
        assert _rel_diff(P, P_scipy) < 1e-9
    else:  # SciPy's own solution is the worse one here (vehicle20: ~1e-8)
        assert res <= res_scipy
    assert _rel_diff(P, _refined(A, B, Q, R, P_scipy)) < 1e-11


@pytest.mark.parametrize("name", ["vehicle4", "vehicle20", "badly_scaled8"])
def test_lqr_closed_loop_and_diagnostics(name):
    A, B, Q, R = CASES[name]()
    K, P, E = lqr(A, B, Q, R)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ P), rtol=1e-12, atol=0)
    assert np.all(np.real(E) < 0)
    np.testing.assert_allclose(
        np.sort_complex(np.asarray(E)), np.sort_complex(np.linalg.eigvals(A - B @ K)), rtol=1e-9
    )
    diagnostics = jax.jit(care_diagnostics)
    diag = diagnostics(A, B, Q, R, P)
    assert diag.relative_residual < 1e-12
    np.testing.assert_allclose(diag.spectral_abscissa, np.max(np.real(E)), rtol=1e-9)
    # Same definition as the NumPy residual, on a P whose residual is not rounding noise.
    P_off = np.asarray(P) * (1 + 1e-6)
    np.testing.assert_allclose(
        diagnostics(A, B, Q, R, P_off).relative_residual,
        _rel_residual(A, B, Q, R, P_off),
        rtol=1e-6,
    )


def test_stable_uncontrollable_mode_is_accepted():
    # Stabilisable but not controllable: the uncontrollable mode is stable.
    A, B, Q, R = np.diag([-1.0, -2.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1)
    np.testing.assert_allclose(
        care(A, B, Q, R), sl.solve_continuous_are(A, B, Q, R), rtol=1e-13, atol=1e-15
    )


# ---------------------------------------------------------------------------------------------
# jit and vmap


def _batch():
    systems = [_random_system(s, 4, 2) for s in (11, 12)] + [_vehicle4()]
    return [np.stack(x) for x in zip(*systems, strict=True)]


def test_jit_and_vmap_match_eager():
    A, B, Q, R = _batch()
    eager = np.stack([care(*args) for args in zip(A, B, Q, R, strict=True)])
    # Normwise: vehicle4's lateral and yaw blocks are decoupled (symmetric levers), so part of P
    # is zero up to rounding noise, which an elementwise comparison would test.
    assert _rel_diff(np.asarray(jax.jit(care)(A[2], B[2], Q[2], R[2])), eager[2]) < 1e-13
    for P, P_eager in zip(np.asarray(jax.jit(jax.vmap(care))(A, B, Q, R)), eager, strict=True):
        assert _rel_diff(P, P_eager) < 1e-13


def test_vmap_failure_is_per_system():
    # One unstabilisable system in a batch gives NaN for it alone, and no exception.
    good, bad = (
        _random_system(5, 2, 1),
        (np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1)),
    )
    A, B, Q, R = (np.stack(x) for x in zip(good, bad, strict=True))
    P = jax.jit(jax.vmap(care))(A, B, Q, R)
    np.testing.assert_allclose(P[0], care(*good), rtol=1e-13)
    assert np.all(np.isnan(P[1]))


# ---------------------------------------------------------------------------------------------
# Derivatives


def _directions(x, symmetric):
    """Basis of perturbations of x (symmetric ones for Q and R), each scaled to its entry, zeros
    to the smallest nonzero one: the vehicle's A mixes kinematic 1s with stiffness terms ~3e4,
    and R is ~1e-10."""
    n, m = x.shape
    x = np.abs(np.asarray(x))
    scale = np.where(x > 0, x, np.min(x[x > 0]))
    for i in range(n):
        for j in range(i if symmetric else 0, m):
            E = np.zeros((n, m))
            E[i, j] = scale[i, j]
            yield (E + E.T) / 2 if symmetric else E


def _objectives(A, B, Q, R, W, V):
    """f(P) = sum(W * P) and g(K) = sum(V * K), stacked, K = R^-1 B^T P formed as `lqr` forms it
    but from `care`: `lqr` refuses a Q that is not PSD (NaN under jit), and the difference
    stencil below leaves the PSD cone on random4 (smallest eigenvalue of Q 7e-4) and carex3."""
    P = care(A, B, Q, R)
    return jnp.stack([jnp.sum(W * P), jnp.sum(V * jnp.linalg.solve((R + R.T) / 2, B.T @ P))])


# Module-level, so that systems of one shape share one compilation.
_objectives_jit = jax.jit(_objectives)
_jac_reverse = jax.jit(jax.jacrev(_objectives, argnums=(0, 1, 2, 3)))
_jac_forward = jax.jit(jax.jacfwd(_objectives, argnums=(0, 1, 2, 3)))


def _check_gradients(args, seed, max_dirs=None):
    """Normwise relative errors of reverse mode against finite differences and forward mode,
    along every basis direction of each argument (or `max_dirs` random ones of them)."""
    rng = np.random.default_rng(seed)
    n, m = args[1].shape
    WV = rng.standard_normal((n, n)), rng.standard_normal((m, n))
    both = lambda *a: _objectives_jit(*a, *WV)
    rev, fwd = _jac_reverse(*args, *WV), _jac_forward(*args, *WV)
    errors = {}
    for k, name in enumerate("ABQR"):
        dirs = list(_directions(args[k], symmetric=name in "QR"))
        if max_dirs is not None and len(dirs) > max_dirs:
            dirs = [dirs[i] for i in rng.choice(len(dirs), max_dirs, replace=False)]
        h = 1e-3  # relative step; fourth-order central differences, truncation ~h^4
        fd = []
        for E in dirs:
            shifted = [
                [a + s * h * E if i == k else a for i, a in enumerate(args)] for s in (2, 1, -1, -2)
            ]
            f2, f1, fm1, fm2 = (np.asarray(both(*s)) for s in shifted)
            fd.append((8 * (f1 - fm1) - (f2 - fm2)) / (12 * h))
        fd = np.array(fd)
        ad = np.array([np.tensordot(np.asarray(rev[k]), E, axes=2) for E in dirs])
        ad_fwd = np.array([np.tensordot(np.asarray(fwd[k]), E, axes=2) for E in dirs])
        errors[name] = (_rel_diff(ad, fd), _rel_diff(ad, ad_fwd))
    return errors


@pytest.mark.parametrize("name", ["random4", "vehicle4"])
def test_gradients_match_finite_differences_and_forward_mode(name):
    args = [jnp.asarray(x) for x in CASES[name]()]
    for arg, (err_fd, err_fwd) in _check_gradients(args, seed=0).items():
        assert err_fd < 1e-6, (arg, err_fd)
        assert err_fwd < 1e-10, (arg, err_fwd)


@pytest.mark.slow
def test_gradients_vehicle20():
    args = [jnp.asarray(x) for x in _vehicle20()]
    for arg, (err_fd, err_fwd) in _check_gradients(args, seed=1, max_dirs=12).items():
        assert err_fd < 1e-6, (arg, err_fd)
        assert err_fwd < 1e-10, (arg, err_fwd)


def _loops(jaxpr) -> list[int]:
    """Sizes (equation counts) of the while/scan loops in a jaxpr, nested ones included."""
    sizes = []
    for eqn in jaxpr.eqns:
        subs = [getattr(s, "jaxpr", s) for v in eqn.params.values() for s in _as_tuple(v)]
        subs = [s for s in subs if hasattr(s, "eqns")]
        if eqn.primitive.name in ("while", "scan"):
            sizes.append(sum(_size(s) for s in subs))
        for s in subs:
            sizes += _loops(s)
    return sorted(sizes)


def _as_tuple(value):
    return value if isinstance(value, (tuple, list)) else (value,)


def _size(jaxpr) -> int:
    subs = [
        getattr(s, "jaxpr", s) for e in jaxpr.eqns for v in e.params.values() for s in _as_tuple(v)
    ]
    return len(jaxpr.eqns) + sum(_size(s) for s in subs if hasattr(s, "eqns"))


def test_derivatives_do_not_iterate():
    # The solver iterates (balancing, sign function, Newton). The implicit derivative must not
    # differentiate through any of that: grad and jvp contain exactly the primal's loops, of the
    # same sizes (differentiating through them would make them carry tangents, or fail).
    args = [jnp.asarray(x) for x in _vehicle4()]
    f = lambda *a: jnp.sum(lqr(*a)[0])
    primal = _loops(jax.make_jaxpr(f)(*args).jaxpr)
    assert len(primal) >= 3
    assert _loops(jax.make_jaxpr(jax.grad(f, argnums=(0, 1, 2, 3)))(*args).jaxpr) == primal
    assert _loops(jax.make_jaxpr(lambda *a: jax.jvp(f, a, a))(*args).jaxpr) == primal


# ---------------------------------------------------------------------------------------------
# Failure discipline

_UNSTABILISABLE = (np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
# (A, B) controllable, but Q = 0 leaves the undamped oscillator undetectable: the Hamiltonian's
# eigenvalues are those of A and -A^T, +-i twice, so no stabilising solution exists.
_IMAGINARY_AXIS = (
    np.array([[0.0, 1.0], [-1.0, 0.0]]),
    np.array([[0.0], [1.0]]),
    np.zeros((2, 2)),
    np.eye(1),
)


@pytest.mark.parametrize(
    "system, match", [(_UNSTABILISABLE, "not stabilisable"), (_IMAGINARY_AXIS, "imaginary axis")]
)
def test_no_stabilising_solution(system, match):
    with pytest.raises(RiccatiError, match=match):
        care(*system)
    with pytest.raises(RiccatiError, match=match):
        lqr(*system)
    assert np.all(np.isnan(jax.jit(care)(*system)))
    K, P, _ = jax.jit(lqr)(*system)
    assert np.all(np.isnan(K)) and np.all(np.isnan(P))


A2, B2, Q2, R2 = _random_system(9, 2, 2)
BAD_INPUTS = {
    "Q not symmetric": ((A2, B2, np.array([[1.0, 0.5], [0.0, 1.0]]), R2), r"Q must be symmetric"),
    "R not symmetric": ((A2, B2, Q2, np.array([[1.0, 0.5], [0.0, 1.0]])), r"R must be symmetric"),
    "R singular": ((A2, B2, Q2, np.diag([1.0, 0.0])), r"R must be positive definite"),
    "R negative": ((A2, B2, Q2, -np.eye(2)), r"R must be positive definite"),
    "A NaN": ((np.array([[np.nan, 0.0], [0.0, 1.0]]), B2, Q2, R2), r"A has non-finite"),
    "B inf": ((A2, np.array([[np.inf, 0.0], [0.0, 1.0]]), Q2, R2), r"B has non-finite"),
    "Q NaN": ((A2, B2, np.full((2, 2), np.nan), R2), r"Q has non-finite"),
}
BAD_SHAPES = {
    "A not square": ((np.ones((2, 3)), B2, Q2, R2), r"A must be .*shape \(n, n\); got \(2, 3\)"),
    "B rows": ((A2, np.ones((3, 2)), Q2, R2), r"B must have shape \(n, m\) = \(2, m\).*\(3, 2\)"),
    "B vector": ((A2, np.ones(2), Q2, R2), r"B must have shape"),
    "Q shape": ((A2, B2, np.eye(3), R2), r"Q must have shape \(n, n\) = \(2, 2\); got \(3, 3\)"),
    "R shape": ((A2, B2, Q2, np.eye(3)), r"R must have shape \(m, m\) = \(2, 2\); got \(3, 3\)"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_values_raise_eagerly(case):
    args, match = BAD_INPUTS[case]
    with pytest.raises(RiccatiError, match=match):
        care(*args)


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_values_give_nan_under_jit(case):
    # The value checks an eager call raises on run on the traced values under jit: the result
    # is NaN, like a failed solve (an asymmetric Q or R used to be symmetrised silently).
    args, _ = BAD_INPUTS[case]
    assert np.all(np.isnan(jax.jit(care)(*args)))


def test_symmetry_tolerance_is_the_same_eager_and_under_jit():
    # Within the symmetry tolerance (relative 1e-10) both accept, and agree; beyond it both
    # refuse (test_bad_values_raise_eagerly, test_bad_values_give_nan_under_jit).
    A, B, Q, R = _random_system(2, 2, 1)
    Q_near = Q + 1e-12 * np.linalg.norm(Q) * np.array([[0.0, 1.0], [0.0, 0.0]])
    P_eager, P_jit = care(A, B, Q_near, R), jax.jit(care)(A, B, Q_near, R)
    assert _rel_diff(np.asarray(P_jit), np.asarray(P_eager)) < 1e-13


@pytest.mark.parametrize("case", list(BAD_SHAPES))
def test_bad_shapes_raise_even_under_jit(case):
    args, match = BAD_SHAPES[case]
    with pytest.raises(ValueError, match=match):
        care(*args)
    with pytest.raises(RiccatiError, match=match):
        jax.jit(care)(*args)


@pytest.mark.slow
def test_second_derivatives_stay_implicit():
    # The JVP rule calls the custom_jvp function again, so reverse-over-reverse works (it would
    # fail on the solver's while loops otherwise) and agrees with differences of the gradient.
    A, B, Q, R = (jnp.asarray(x) for x in _random_system(2, 2, 1))
    f = lambda a: jnp.sum(care(a, B, Q, R) ** 2)
    hessian = jax.jit(jax.jacrev(jax.jacrev(f)))(A)
    grad, h = jax.jit(jax.grad(f)), 1e-5
    fd = np.stack(
        [(grad(A + h * E) - grad(A - h * E)) / (2 * h) for E in np.eye(4).reshape(4, 2, 2)], axis=-1
    ).reshape(2, 2, 2, 2)
    assert _rel_diff(np.asarray(hessian), fd) < 1e-7


# ---------------------------------------------------------------------------------------------
# CAREX: the benchmark collection for the continuous-time algebraic Riccati equation, J. Abels
# and P. Benner, "CAREX - a collection of benchmark examples for continuous-time algebraic
# Riccati equations (version 2.0)", SLICOT Working Note 1999-14 (first version: P. Benner,
# A. J. Laub, V. Mehrmann, TU Chemnitz-Zwickau report SPC 95_23, 1995), default parameters, as
# SciPy's own test-suite uses it (scipy/linalg/tests/test_solvers.py, TestSolveContinuousAre).
# The small examples are transcribed; #6, #15, #18, #19 and #20 are read from the .npz files
# SciPy's tests read. SciPy marks #7, #12, #17, #19 and #20 as known failures of its absolute
# residual test ("Bad residual accuracy"); of those only #20 has no solution here.


def _carex_small(k: int):
    """Example k (1..17, not 6 or 15) as (A, B, Q, R), float64."""
    if k == 1:
        A, B, Q, R = [[0, 1], [0, 0]], [[0], [1]], np.diag([1.0, 2.0]), 1
    elif k == 2:
        A, B, Q, R = [[4, 3], [-4.5, -3.5]], [[1], [-1]], [[9, 6], [6, 4]], 1
    elif k == 3:  # Q indefinite (smallest eigenvalue -5e-4: the data are rounded)
        A = [
            [0, 1, 0, 0],
            [0, -1.89, 0.39, -5.53],
            [0, -0.034, -2.98, 2.43],
            [0.034, -0.0011, -0.99, -0.21],
        ]
        B = [[0, 0], [0.36, -1.6], [-0.95, -0.032], [0.03, 0]]
        Q = [
            [2.313, 2.727, 0.688, 0.023],
            [2.727, 4.271, 1.148, 0.323],
            [0.688, 1.148, 0.313, 0.102],
            [0.023, 0.323, 0.102, 0.083],
        ]
        R = np.eye(2)
    elif k == 4:  # Q indefinite (eigenvalues -0.137 .. 1.24)
        main = [-0.991, -1.051, -1.118, -1.548, -1.64, -1.721, -1.823, -1.943]
        sup = [0.529, 0.596, 0.596, 0.718, 0.799, 0.901, 1.021]
        A = np.diag(main) + np.diag(sup, 1) + np.diag([0.522] * 3 + [0.922] * 4, -1)
        B = (
            1e-3
            * np.array(
                [
                    [3.84, 4.00, 37.60, 3.08, 2.36, 2.88, 3.08, 3.00],
                    [-2.88, -3.04, -2.80, -2.32, -3.32, -3.82, -4.12, -3.96],
                ]
            ).T
        )
        Q = np.eye(8) * [1, 1, 1, 1, 0.1, 0.1, 0.1, 0.1]
        for i, j, v in ((0, 4, 0.5), (0, 7, 0.1), (1, 4, 0.1), (2, 5, 0.5)):
            Q[i, j] = Q[j, i] = v
        R = np.eye(2)
    elif k == 5:
        A = np.zeros((9, 9))
        A[:5, [0, 1, 2, 3, 4, 8]] = [
            [-4.019, 5.120, 0, 0, -2.082, 0.870],
            [-0.346, 0.986, 0, 0, -2.340, 0.970],
            [-7.909, 15.407, -4.069, 0, -6.450, 2.680],
            [-21.816, 35.606, -0.339, -3.870, -17.800, 7.390],
            [-60.196, 98.188, -7.907, 0.340, -53.008, 20.400],
        ]
        A[5, [4, 5, 7]] = [94.0, -147.2, 53.2]
        A[6, [5, 6]] = [94.0, -147.2]
        A[7, [5, 7]] = [12.8, -31.6]
        A[8, [4, 7, 8]] = [12.8, 18.8, -31.6]
        B = np.zeros((9, 3))
        B[:5] = [
            [0.010, -0.011, -0.151],
            [0.003, -0.021, 0],
            [0.009, -0.059, 0],
            [0.024, -0.162, 0],
            [0.068, -0.445, 0],
        ]
        Q, R = np.eye(9), np.eye(3)
    elif k == 7:
        A, B, Q, R = np.diag([1.0, -2.0]), [[1e-6], [0]], np.ones((2, 2)), 1
    elif k == 8:
        A, B = np.diag([-0.1, -0.02]), [[0.1, 0], [0.001, 0.01]]
        Q, R = [[100, 1000], [1000, 10000]], np.ones((2, 2)) + np.diag([1e-6, 0])
    elif k == 9:
        A, B, Q, R = [[0, 1e6], [0, 0]], [[0], [1]], np.eye(2), 1
    elif k == 10:
        A, B, Q, R = [[1.0000001, 1], [1, 1.0000001]], np.eye(2), np.eye(2), np.eye(2)
    elif k == 11:  # Q indefinite; see test_carex11_has_no_stabilising_solution
        A, B, Q, R = [[3, 1], [4, 2]], [[1], [1]], [[-11, -5], [-5, -2]], 1
    elif k == 12:
        V = np.array([[1.0, -2, -2], [-2, 1, -2], [-2, -2, 1]])
        A = np.array([[7e6, 2e6, 0], [2e6, 6e6, -2e6], [0, -2e6, 5e6]]) / 3
        B, Q, R = np.eye(3), V @ np.diag([1e-6, 1, 1e6]) @ V / 9, 1e6 * np.eye(3)
    elif k == 13:
        A = [[0, 0.4, 0, 0], [0, 0, 0.345, 0], [0, -0.524e6, -0.465e6, 0.262e6], [0, 0, 0, -1e6]]
        B, Q, R = [[0], [0], [0], [1e6]], np.diag([1.0, 0, 1, 0]), 1
    elif k == 14:
        A = sl.block_diag([[-1e-6, 1], [-1, -1e-6]], [[1e-6, 1], [-1, 1e-6]])
        B, Q, R = np.ones((4, 1)), np.ones((4, 4)), 1
    elif k == 16:  # the second difference on a ring of 64
        A = -2 * np.eye(64) + np.eye(64, k=1) + np.eye(64, k=-1)
        A[0, -1] = A[-1, 0] = 1
        B = Q = R = np.eye(64)
    elif k == 17:  # a chain of 21 integrators, input at the end, the first state weighted
        A, B, Q, R = np.eye(21, k=1), np.eye(21)[:, -1:], np.diag(np.eye(21)[0]), 1
    else:
        raise ValueError(f"CAREX example {k} is not transcribed")
    return tuple(np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, Q, R))


_CAREX_FILES = (6, 15, 18, 19, 20)


def _carex(k: int):
    """CAREX example k, 1..20, as (A, B, Q, R)."""
    if k not in _CAREX_FILES:
        return _carex_small(k)
    path = Path(sl.__file__).parent / "tests" / "data" / f"carex_{k}_data.npz"
    if not path.exists():
        pytest.skip(f"{path} (SciPy's test data) is not installed")
    with np.load(path) as data:
        return tuple(np.atleast_2d(np.asarray(data[x], dtype=float)) for x in "ABQR")


def _closed_loop(A, B, R, P):
    F = np.linalg.solve(np.linalg.cholesky(R), B.T).T
    return A - F @ (F.T @ P)


def _residual_and_scale(A, B, Q, R, P):
    """||R(P)||_F and the denominator of `_rel_residual`."""
    F = np.linalg.solve(np.linalg.cholesky(R), B.T).T
    Y = F.T @ P
    res = A.T @ P + P @ A - Y.T @ Y + Q
    scale = 2 * np.linalg.norm(A.T @ P) + np.linalg.norm(Y.T @ Y) + np.linalg.norm(Q)
    return np.linalg.norm(res), scale


def _lyapunov_inverse_norm(Ac, iters=30):
    """||L^-1||_2, L(X) = Ac^T X + X Ac, by power iteration on L^-* L^-1 (L*(Y) = Ac Y + Y Ac^T)
    with SciPy's Bartels-Stewart solver."""
    Z = np.random.default_rng(0).standard_normal(Ac.shape)
    Z = Z + Z.T
    for _ in range(iters):
        X = sl.solve_continuous_lyapunov(Ac.T, Z / np.linalg.norm(Z))
        Z = sl.solve_continuous_lyapunov(Ac, X)
    return np.linalg.norm(X)


def _distance_bound(A, B, Q, R, P, P_other):
    """First-order bound on ||P - P_other||_F from the two residuals (each plus its rounding
    error, eps times its scale): P - P_other ~ L^-1(R(P_other) - R(P)), L the Lyapunov operator
    of the closed loop of P."""
    eps = np.finfo(float).eps
    size = sum(
        r + eps * scale for r, scale in (_residual_and_scale(A, B, Q, R, X) for X in (P, P_other))
    )
    return _lyapunov_inverse_norm(_closed_loop(A, B, R, P)) * size


# Slow (compilation per shape, and the Kronecker solves at n = 64, 100): on 2 shared cores n =
# 30, 39, 64, 21, 100, 60 took 2, 2, 11, 4, 120 and 9 s.
_CAREX_SLOW = (6, 15, 16, 17, 18, 19)
_CAREX_SOLVED = [k for k in range(1, 20) if k not in (11, *_CAREX_SLOW)] + [
    pytest.param(k, marks=pytest.mark.slow) for k in _CAREX_SLOW
]


@pytest.mark.parametrize("k", _CAREX_SOLVED)
def test_carex_solved_at_least_as_well_as_scipy(k):
    # Every example with a stabilising solution, the indefinite-Q #3 and #4 included: residual
    # no larger than SciPy's (twice it, or eps), closed loop Hurwitz, and P within twice the
    # first-order distance the two residuals allow from SciPy's P (on #14, whose closed loop
    # has eigenvalues at -5e-13, that distance is 4e-4 relative: the problem, not a solver).
    A, B, Q, R = _carex(k)
    P = np.asarray(care(A, B, Q, R))
    P_scipy = sl.solve_continuous_are(A, B, Q, R)
    res, res_scipy = _rel_residual(A, B, Q, R, P), _rel_residual(A, B, Q, R, P_scipy)
    np.testing.assert_array_equal(P, P.T)
    assert res <= 2 * max(res_scipy, np.finfo(float).eps), (res, res_scipy)
    assert np.max(np.linalg.eigvals(_closed_loop(A, B, R, P)).real) < 0
    assert np.linalg.norm(P - P_scipy) <= 2 * _distance_bound(A, B, Q, R, P, P_scipy)


def test_carex11_has_no_stabilising_solution():
    # CAREX #11 (Q indefinite) is flagged, not solved: X = [[2, 1], [1, 1]] solves it exactly and
    # its closed loop A - B B^T X = [[0, -1], [1, 0]] has eigenvalues +-i, so the Hamiltonian,
    # similar to [[A - GX, -G], [0, -(A - GX)^T]], has +-i (twice: its characteristic
    # polynomial is (s^2 + 1)^2) and no stabilising solution exists. SciPy returns
    # X + 4e-8 I, whose closed loop eigenvalues -4e-8 +- i are the rounding of +-i.
    A, B, Q, R = _carex(11)
    X = np.array([[2.0, 1.0], [1.0, 1.0]])
    np.testing.assert_array_equal(A.T @ X + X @ A - X @ B @ B.T @ X + Q, np.zeros((2, 2)))
    np.testing.assert_array_equal(A - B @ B.T @ X, [[0.0, -1.0], [1.0, 0.0]])
    with pytest.raises(RiccatiError, match="imaginary axis"):
        care(A, B, Q, R)
    assert np.all(np.isnan(jax.jit(care)(A, B, Q, R)))


def test_carex20_too_large_is_refused():
    # n = 421: each Kronecker Lyapunov solve would need 8 n^4 = 250 GB. Refused before any work,
    # as a shape error, so under jit too (SciPy's residual there is 4e-5).
    args = _carex(20)
    for solve in (care, jax.jit(care)):
        with pytest.raises(RiccatiError, match=rf"n = 421 states; .* at most .* = {MAX_STATES}"):
            solve(*args)


def test_indefinite_and_asymmetric_q_under_vmap():
    # The stabilising P of an indefinite Q need not be PSD (CAREX #4). A batch of CAREX #3
    # (indefinite Q), a PSD system with Q made asymmetric, and a PSD one: the first and last as
    # eager, the asymmetric one NaN (eager care refuses it), for it alone.
    assert np.linalg.eigvalsh(np.asarray(care(*_carex(4))))[0] < 0
    systems = [_carex(3), _random_system(11, 4, 2), _random_system(12, 4, 2)]
    systems[1][2][0, 1] += 0.5
    with pytest.raises(RiccatiError, match="Q must be symmetric"):
        care(*systems[1])
    P = jax.jit(jax.vmap(care))(*(np.stack(x) for x in zip(*systems, strict=True)))
    for k in (0, 2):
        assert _rel_diff(np.asarray(P[k]), np.asarray(care(*systems[k]))) < 1e-13
    assert np.all(np.isnan(P[1]))


def test_lqr_refuses_indefinite_q():
    # An indefinite Q that care solves (double integrator, Q = diag(1, -0.5): the Hamiltonian's
    # s^2 = (-0.5 +- sqrt(0.25 - 4)) / 2 are not real, so no s is imaginary); lqr refuses it,
    # naming Q, and under jit gives NaN.
    A, B, Q, R = (
        np.array([[0.0, 1.0], [0.0, 0.0]]),
        np.array([[0.0], [1.0]]),
        np.diag([1.0, -0.5]),
        np.eye(1),
    )
    P = np.asarray(care(A, B, Q, R))
    assert np.max(np.linalg.eigvals(_closed_loop(A, B, R, P)).real) < 0
    with pytest.raises(
        RiccatiError,
        match=r"Q must be positive semi-definite for LQR design \(lqr; care accepts any "
        r"symmetric Q\); its eigenvalues span \[-0\.5, 1\]",
    ):
        lqr(A, B, Q, R)
    assert all(np.all(np.isnan(x)) for x in jax.jit(lqr)(A, B, Q, R))


def test_gradients_indefinite_q():
    # The implicit derivative holds for any symmetric Q (CAREX #3: same shapes as random4).
    args = [jnp.asarray(x) for x in _carex(3)]
    for arg, (err_fd, err_fwd) in _check_gradients(args, seed=0).items():
        assert err_fd < 1e-6, (arg, err_fd)
        assert err_fwd < 1e-10, (arg, err_fwd)
