# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 3. Active guidance: linearisation, modes, LQR, and Figures 9-11
#
# Section 4 of the paper puts an actuator in parallel with each guide spring, designs a
# state-feedback law $u = -KX$ by LQR on a linear model $\dot X = AX + Bu + Gw$ (eq. 9) with
# $Q = \mathrm{diag}(1, 4, 5, 1)$, $R = 10^{-10} I$, prints the resulting $K$ and the passive and
# active eigenvalues, and shows the active vehicle's body motion and front inner guide force
# (Figures 9-11). This notebook rebuilds each step with the library and says which printed
# numbers it reproduces and which it contradicts (the full report: `docs/reproduction.md`).

# %% [markdown]
# **Problem size.** `JAXTRACK_NB_QUICK=1` (CI) uses fewer speeds in the eigenvalue-vs-speed
# plot; the three 20 m/s runs of Figures 9-11 are the same in both modes.

# %%
import os

QUICK = os.environ.get("JAXTRACK_NB_QUICK", "0") == "1"
LOCUS_SPEEDS = [10.0, 20.0, 30.0] if QUICK else [6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0,
                                                  22.0, 25.0, 28.0, 31.0, 35.0, 40.0]
print("quick mode" if QUICK else "full mode", "- eigenvalue-vs-speed plot at", LOCUS_SPEEDS, "m/s")

# %%
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg
from IPython.display import Image, display

import jaxtrack as jt
from jaxtrack import plots

FIG = Path("figures")
FIG.mkdir(exist_ok=True)
vehicle = jt.VehicleParams.paper()
track = jt.Track.paper()
V = 20.0
# The paper's printed numbers (jt.paper, their one home; weights on [y_b, dy_b, phi_b, dphi_b])
PRINTED_PASSIVE = np.array(jt.paper.PASSIVE_EIGENVALUES)
PRINTED_ACTIVE = np.array(jt.paper.ACTIVE_EIGENVALUES)
Q_PAPER = np.diag(jt.paper.Q_DIAG)
R_PAPER = jt.paper.R * np.eye(4)


def save(fig, name):
    fig.savefig(FIG / name, dpi=120, bbox_inches="tight")


def fmt(z):
    z = complex(z)
    return f"{z.real:9.3f}" if abs(z.imag) < 1e-9 else f"{z.real:8.3f}{z.imag:+8.3f}i"


def paired_error(model_eigs, printed):
    """Each printed eigenvalue's relative distance to the nearest model eigenvalue."""
    model_eigs = np.asarray(model_eigs)
    return np.array([np.min(np.abs(model_eigs - p)) / abs(p) for p in printed])


# %% [markdown]
# ## Linearisation
#
# `jaxtrack.linearize` differentiates (forward-mode AD) the same vector field that the
# simulator integrates, at rest on straight track: $A = \partial f/\partial X$,
# $B = \partial f/\partial u$ (the four actuator forces), $G = \partial f/\partial w$ with
# $w = [1/R, \theta]$. Nothing is written by hand, so the linear model contains every term of
# the nonlinear one, including the rail's chord offsets at the guiding tires.
#
# A check of the linearisation against the nonlinear model: the steady state on a constant
# curve, $X_\infty = -A^{-1}Gw$, against the end of the notebook-1 run on the 720 m arc.

# %%
t0 = time.perf_counter()
ss = jt.linearize(vehicle, V)
print(f"A {ss.A.shape}, B {ss.B.shape}, G {ss.G.shape} in {time.perf_counter() - t0:.1f} s")
theta = float(track.cant(200.0))
x_lin = np.asarray(ss.steady_state(w=[1 / 720.0, theta]))
passive = jt.simulate(vehicle, track, V)
st = passive.summary()["quantities"]
print(f"steady y_b  : linear {x_lin[0] * 1e3:.5f} mm,   nonlinear run {st['y_body_m']['steady'] * 1e3:.5f} mm")
print(f"steady phi_b: linear {x_lin[2] * 1e3:.5f} mrad, nonlinear run "
      f"{st['yaw_body_rad']['steady'] * 1e3:.5f} mrad")
# G is linear in w, i.e. uses v^2 kappa - g theta; the nonlinear model has the exact
# v^2 kappa cos(theta) - g sin(theta). The cant that gives the linear model the same net
# lateral force:
g, kap = float(vehicle.g), 1 / 720.0
theta_eq = np.sin(theta) + V**2 * kap * (1 - np.cos(theta)) / g
x_eq = np.asarray(ss.steady_state(w=[kap, theta_eq]))
print(f"steady y_b  : linear with the exact cant projection {x_eq[0] * 1e3:.5f} mm")

# %% [markdown]
# The yaw angles agree to 5 digits; the lateral displacements differ by 0.2 %, which is the
# small-angle cant of the linear model: given the cant at which its net lateral force equals
# the exact $v^2\kappa\cos\theta - g\sin\theta$, it matches the nonlinear run.
#
# ## Modes
#
# Twenty states give ten modes (pairs counted once). Each is labelled by where its
# eigenvector's displacement lives (body lateral, body yaw, beam lateral, beam yaw; yaw
# weighted by its lever arm).

# %%
m = jt.modes(ss, vehicle)
print(f"{'eigenvalue [1/s]':>20s} {'f_n [Hz]':>9s} {'zeta':>6s}  label")
for lam, f, z, lab in zip(m.eigenvalues, m.f_n_Hz, m.damping_ratio, m.labels, strict=True):
    print(f"{fmt(lam):>20s} {f:9.3f} {z:6.3f}  {lab}")
body_eigs = np.array([lam for lam, lab in zip(m.eigenvalues, m.labels, strict=True)
                      if lab.startswith("body")])

# %% [markdown]
# The body modes against the printed passive eigenvalues $-3.86 \pm 10.36i$ and
# $-2.41 \pm 9.35i$, for the full model and for the two 4-state body models: *condensed*
# (beams eliminated as quasi-static) and *truncated* (beams locked on the rail: the paper's
# eqs. (5)-(6)). The guide-spring stiffness and damping are not printed; the assumed
# $K_g$ = 240 kN/m, $C_g$ = 14 kN s/m were fitted to these two pairs (docs/model.md section 8),
# so this is a consistency check, not an independent prediction.

# %%
models = {"full": ss, "condensed": jt.body_model(vehicle, V, "condensed"),
          "truncated": jt.body_model(vehicle, V, "truncated")}
print(f"{'model':>10s} {'body eigenvalues (Im > 0)':>40s} {'max rel. error vs printed':>27s}")
for name, s in models.items():
    if name == "full":
        e = body_eigs
    else:
        e = np.asarray(s.eigenvalues())
        e = e[e.imag > 0]
    err = paired_error(e, PRINTED_PASSIVE)
    print(f"{name:>10s} {', '.join(fmt(x) for x in sorted(e, key=abs)):>40s} {err.max():27.1%}")

# %%
BODY_LABELS = ("body yaw", "body lateral")
loci = {lab: [] for lab in BODY_LABELS}
for v in LOCUS_SPEEDS:
    mv = jt.modes(jt.linearize(vehicle, v), vehicle)
    for lab in BODY_LABELS:
        found = [lam for lam, lb in zip(mv.eigenvalues, mv.labels, strict=True) if lb == lab]
        loci[lab].append(found[0] if found else np.nan)
fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), layout="constrained")
ax = axes[0]
ax.plot(m.eigenvalues.real, m.eigenvalues.imag, "o", color="tab:blue", label="model, 20 m/s")
ax.plot(m.eigenvalues.real, -m.eigenvalues.imag, "o", color="tab:blue")
ax.plot(PRINTED_PASSIVE.real, PRINTED_PASSIVE.imag, "kx", ms=10, mew=2, label="printed (passive)")
ax.set_xscale("symlog", linthresh=10)
ax.set_xlabel("Re $\\lambda$ [1/s] (symlog)")
ax.set_ylabel("Im $\\lambda$ [rad/s]")
ax.set_title("All 20 passive eigenvalues at 20 m/s: body modes near 10 rad/s, beams fast")
ax.grid(alpha=0.4)
ax.legend(fontsize=8)
ax = axes[1]
for lab, c in zip(BODY_LABELS, ("tab:blue", "tab:orange"), strict=True):
    z = np.array(loci[lab], dtype=complex)
    ax.plot(z.real, z.imag, "o-", color=c, label=f"{lab} mode vs speed")
    for v, zz in zip(LOCUS_SPEEDS, z, strict=True):
        ax.annotate(f"{v:g}", (zz.real, zz.imag), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
ax.plot(PRINTED_PASSIVE.real, PRINTED_PASSIVE.imag, "kx", ms=10, mew=2, label="printed (20 m/s)")
ax.set_xlabel("Re $\\lambda$ [1/s]")
ax.set_ylabel("Im $\\lambda$ [rad/s]")
ax.set_title("Body modes vs speed (labels: v in m/s)")
ax.grid(alpha=0.4)
ax.legend(fontsize=8)
save(fig, "03_passive_eigenvalues.png")
plt.show()

# %% [markdown]
# ## The Riccati solve, against scipy
#
# `jaxtrack.care` solves $A^\top P + PA - PBR^{-1}B^\top P + Q = 0$ in pure JAX (balanced sign
# function plus Newton-Kleinman refinement; differentiable by implicit differentiation).
# Compared with `scipy.linalg.solve_continuous_are` on the condensed body model with the
# printed weights, and on the 20-state model with $Q$ on the body states only (singular
# $Q$): the weights span 11 orders of magnitude ($R = 10^{-10}$).

# %%
for name, s in (("condensed (4 states)", models["condensed"]), ("full (20 states)", ss)):
    n = s.n_states
    Q = np.zeros((n, n))
    idx = np.array(s.body_indices)
    Q[np.ix_(idx, idx)] = Q_PAPER
    t0 = time.perf_counter()
    P = np.asarray(jt.care(s.A, s.B, Q, R_PAPER))
    t_jax = time.perf_counter() - t0
    t0 = time.perf_counter()
    P_sp = scipy.linalg.solve_continuous_are(np.asarray(s.A), np.asarray(s.B), Q, R_PAPER)
    t_sp = time.perf_counter() - t0
    d = jt.care_diagnostics(s.A, s.B, Q, R_PAPER, P)
    print(f"{name}: ||P_jax - P_scipy|| / ||P_scipy|| = "
          f"{np.linalg.norm(P - P_sp) / np.linalg.norm(P_sp):.2e}; CARE residual "
          f"{float(d.relative_residual):.1e}, closed-loop abscissa "
          f"{float(d.spectral_abscissa):.3f} 1/s  (jax {t_jax:.2f} s incl. compile, "
          f"scipy {t_sp * 1e3:.1f} ms)")
    assert np.linalg.norm(P - P_sp) <= 1e-6 * np.linalg.norm(P_sp)

# %% [markdown]
# ## The printed K: reproduced or contradicted?
#
# The printed gain (eq. 11, "106 x" read as $10^6$) with the state order the text states,
# $[y_b, \dot y_b, \phi_b, \dot\phi_b]$, has columns 2 and 4 with the sign pattern of yaw
# gains. Read as $[y_b, \phi_b, \dot y_b, \dot\phi_b]$ ("positions first") it is physically
# consistent. Both readings, on the three models, against the printed active eigenvalues
# $-674.81, -131.66, -0.47, -6.42$:

# %%
print(f"{'reading':>16s} {'model':>10s} {'stable':>7s} {'max Re':>9s}  eigenvalues nearest "
      "the printed ones (rel. error)")
closed = {}
for cols in ("positions_first", "stated"):
    K = jt.paper_gain(cols)
    for name, s in models.items():
        e = np.asarray(s.closed_loop(K).eigenvalues())
        closed[cols, name] = e
        near = [e[np.argmin(np.abs(e - p))] for p in PRINTED_ACTIVE]
        err = paired_error(e, PRINTED_ACTIVE)
        print(f"{cols:>16s} {name:>10s} {str(bool(e.real.max() < 0)):>7s} {e.real.max():9.3f}  "
              + ", ".join(f"{fmt(z).strip()} ({r:.0%})" for z, r in zip(near, err, strict=True)))

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), layout="constrained")
marks = {"full": "o", "condensed": "s", "truncated": "^"}
for ax, cols in zip(axes, ("positions_first", "stated"), strict=True):
    for name in models:
        e = closed[cols, name]
        ax.plot(e.real, e.imag, marks[name], mfc="none", ms=8, label=f"{name} model")
    ax.plot(PRINTED_ACTIVE, np.zeros(4), "kx", ms=11, mew=2, label="printed active")
    ax.axvline(0, color="tab:red", lw=1)
    ax.set_xscale("symlog", linthresh=1)
    ax.set_xlabel("Re $\\lambda$ [1/s] (symlog)")
    ax.set_ylabel("Im $\\lambda$ [rad/s]")
    ax.set_title(f"closed loop under the printed K, columns read '{cols}'")
    ax.grid(alpha=0.4)
    ax.legend(fontsize=8)
save(fig, "03_printed_K_eigenvalues.png")
plt.show()

# %% [markdown]
# Read as stated, $K$ destabilises every model (a real pole near +22 1/s). Read positions
# first, it stabilises all three, and on the truncated model (beams locked, the paper's own
# eqs. (5)-(6)) it reproduces the printed eigenvalues within ~12 % (the slowest, -0.47, is the
# worst; the others within 3 %). With the beam and tire compliance in series (condensed, full)
# the fast poles are slower.
#
# ### The gain of the printed weights
#
# LQR with the printed $Q = \mathrm{diag}(1, 4, 5, 1)$ and $R = 10^{-10}I$ on the body model:

# %%
K_lqr, _, E_lqr = jt.lqr_gain(models["condensed"], np.diag(Q_PAPER), 1e-10)
K_lqr = np.asarray(K_lqr)
K_pr = jt.paper_gain("positions_first")
print("K of the printed weights (condensed model) [1e6 N per m, m/s, rad, rad/s]:")
print(np.array2string(K_lqr / 1e6, precision=4, suppress_small=True))
print("printed K (positions first, in the order y_b, dy_b, phi_b, dphi_b) [1e6 ...]:")
print(np.array2string(K_pr / 1e6, precision=3))
print(f"max |K_lqr| / max |K_printed| = {np.abs(K_lqr).max() / np.abs(K_pr).max():.4f}; "
      f"closed-loop eigenvalues {', '.join(fmt(z).strip() for z in np.asarray(E_lqr))}")

# %% [markdown]
# The printed weights give a gain about 30 times smaller than the printed one and a complex
# yaw pair, not four real poles: **the printed K does not follow from the printed Q and R** on
# this plant. Inverse LQR asks which diagonal weights would make the printed K optimal (a
# linear least-squares problem once K is given):

# %%
inv = jt.inverse_lqr(models["truncated"], K_pr)
print(f"Q/R on [y_b, dy_b, phi_b, dphi_b] = {np.array2string(inv.q_over_r, precision=3)}; "
      f"relative residual {inv.relative_residual:.1e}; P positive definite: "
      f"{inv.P_positive_definite}")
q = inv.q_over_r * 1e-12
K_inv, _, E_inv = jt.lqr_gain(models["truncated"], q, 1e-12)
print(f"redesign with R = 1e-12 I, Q = diag({', '.join(f'{x:.3g}' for x in q)}): K within "
      f"{np.linalg.norm(np.asarray(K_inv) - K_pr) / np.linalg.norm(K_pr):.1%} of the printed K, "
      f"eigenvalues {', '.join(fmt(z).strip() for z in np.sort(np.asarray(E_inv).real))}")

# %% [markdown]
# The printed K *is* (to its printed digits) an LQR gain of this plant, but for
# $Q/R \approx \mathrm{diag}(1.2, 5.0, 42, 1.0)\times 10^{12}$: the lateral weights and the yaw-rate
# weight match the printed $Q$ read positions first, the yaw-angle weight (~42 vs 4) and $R$
# ($10^{-12}$ vs $10^{-10}$) do not.
#
# ## Figures 9-11: passive vs active on the paper's track
#
# Three runs at 20 m/s: passive, the printed K (positions first), and the LQR gain of the
# printed weights.

# %%
runs = {"passive": passive}
t0 = time.perf_counter()
runs["printed K"] = jt.simulate(vehicle, track, V, controller=jt.paper_controller())
runs["LQR of printed Q, R"] = jt.simulate(vehicle, track, V,
                                          controller=jt.lqr_controller(vehicle, V))
print(f"two active runs in {time.perf_counter() - t0:.1f} s (first includes compilation)")
cols = {k: r.columns() for k, r in runs.items()}
t = cols["passive"]["t_s"]
styles = {"passive": ("k", "-"), "printed K": ("tab:red", "-"),
          "LQR of printed Q, R": ("tab:blue", "--")}

fig, axes = plt.subplots(2, 2, figsize=(13, 8), layout="constrained")
for name, c in cols.items():
    col, ls = styles[name]
    axes[0, 0].plot(t, c["y_body_m"] * 1e3, color=col, ls=ls, label=name)
    axes[0, 1].plot(t, c["yaw_body_rad"] * 1e3, color=col, ls=ls, label=name)
    axes[1, 0].plot(t, c["guide_force_front_inner_N"], color=col, ls=ls, label=f"{name}: spring")
    if name != "passive":
        axes[1, 0].plot(t, c["guide_force_front_inner_N"] + c["actuator_force_front_inner_N"],
                        color=col, ls=":", lw=1.2, label=f"{name}: spring + actuator")
        for u, uc in zip(plots.UNITS, plots.UNIT_COLORS, strict=True):
            axes[1, 1].plot(t, c[f"actuator_force_{u}_N"], color=uc, ls=ls, lw=1.2,
                            label=f"{u.replace('_', ' ')} ({name})")
titles = [("Figure 9: body lateral displacement", "y_b [mm]"),
          ("Figure 10: body yaw angle", "phi_b [mrad]"),
          ("Figure 11: front inner guide force", "force [N]"),
          ("actuator forces (solid: printed K, dashed: LQR of printed Q, R)", "force [N]")]
for ax, (title, ylab) in zip(axes.ravel(), titles, strict=True):
    ax.set_title(title)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylab)
    ax.grid(alpha=0.4)
    ax.legend(fontsize=7, ncol=2)
save(fig, "03_figures_9_10_11.png")
plt.show()

# %%
print(f"{'run':>20s} {'peak|y_b| mm':>13s} {'peak|phi_b| mrad':>17s} {'F_fi spring N':>16s} "
      f"{'F_fi spring+act N':>18s} {'peak|u| N':>10s}")
ref = None
for name, c in cols.items():
    yb, ph = np.abs(c["y_body_m"]).max(), np.abs(c["yaw_body_rad"]).max()
    act = c.get("actuator_force_front_inner_N", np.zeros_like(t))
    f, fa = c["guide_force_front_inner_N"], c["guide_force_front_inner_N"] + act
    umax = max(np.abs(c.get(f"actuator_force_{u}_N", np.zeros(1))).max() for u in plots.UNITS)
    ref = ref or (yb, ph)
    print(f"{name:>20s} {yb * 1e3:7.3f} ({1 - yb / ref[0]:4.0%}) {ph * 1e3:9.4f} ({1 - ph / ref[1]:4.0%})"
          f" {f.min():7.0f}..{f.max():<7.0f} {fa.min():8.0f}..{fa.max():<8.0f} {umax:10.0f}")

# %% [markdown]
# The active runs reduce the body's lateral displacement and yaw as Figures 9 and 10 show
# (printed K: about -70 % and -85 %). Figure 11's "guiding forces also decrease violently" is
# **not** reproduced: the feedback holds the body on the track centreline, away from the rail
# chord it would follow, so it *loads* the guide springs (the front inner spring force spans
# several times its passive range) while the load on the guiding tires, spring plus actuator,
# stays about the passive one: in steady curving that load is fixed by the curving balance,
# so an actuator in parallel with the spring can only move it between spring and actuator.
#
# The library's comparison figure for the printed-K run:

# %%
p = plots.plot_comparison(cols["passive"], cols["printed K"], ("passive", "active (printed K)"),
                          FIG / "03_comparison_passive_active.png")
display(Image(filename=str(p)))

# %% [markdown]
# ## What this notebook found
#
# * The linearisation reproduces the nonlinear steady curving state; its body modes lie within
#   4 % of the printed passive eigenvalues (by construction of the assumed $K_g$, $C_g$).
# * `jaxtrack.care` agrees with scipy to ~1e-11 (4 states) and ~1e-9 (20 states) relative.
# * The printed K, read as stated, destabilises the model; read positions first, it reproduces
#   the printed active eigenvalues within ~12 % on the paper's beam-locked body model.
# * The printed Q, R do not give the printed K (30x smaller gain, complex yaw pair); the
#   printed K is an LQR gain for $Q/R \approx \mathrm{diag}(1.2, 5.0, 42, 1.0)\times10^{12}$.
# * Figures 9-10 (body motion reduced) are reproduced; Figure 11 (guide forces reduced) is not:
#   the actuators take over load from the springs rather than removing it.
