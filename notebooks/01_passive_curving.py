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
# # 1. Passive curving: the paper's run at 20 m/s
#
# The track-inspection vehicle of the paper (section 3) runs at 20 m/s from a straight, through
# a 60 m cubic-parabola transition, onto a canted circular arc (R = 720 m, 90 mm cant, 3 deg).
# This notebook reproduces Figures 2 and 3, explains the four guide forces (inner/outer,
# front/rear), checks the guiding tires' contact margins, and checks the steady curving balance
# against the analytic uncompensated acceleration $v^2/R\,\cos\theta - g\sin\theta$.
#
# The model and its departures from the printed equations are in `docs/model.md`; the section
# lengths of the track are assumptions (`Track.paper`), because the paper's Figure 2 is missing.

# %% [markdown]
# **Problem size.** `JAXTRACK_NB_QUICK=1` (what CI sets) shortens the speed scan; everything
# else is the same in both modes.

# %%
import os

QUICK = os.environ.get("JAXTRACK_NB_QUICK", "0") == "1"
SCAN_SPEEDS = [12.0, 19.0, 22.0] if QUICK else [12.0, 14.0, 16.0, 18.0, 19.0, 20.0, 21.0, 22.0]
print("quick mode" if QUICK else "full mode", "- speed scan:", SCAN_SPEEDS, "m/s")

# %%
import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, display

import jaxtrack as jt
from jaxtrack import plots

FIG = Path("figures")
FIG.mkdir(exist_ok=True)
UNITS = plots.UNITS  # front inner, front outer, rear inner, rear outer


def save(fig, name):
    """Save a figure under notebooks/figures/ (and let the inline backend show it)."""
    fig.savefig(FIG / name, dpi=120, bbox_inches="tight")
    return FIG / name


# %% [markdown]
# ## The track (Figure 2)
#
# Straight (30 m), cubic-parabola transition (60 m: the curvature and the cant grow linearly),
# arc (150 m). Every track function is smoothed over a 2 m window so the cant's second
# derivative, which drives the body through its C.G. height, stays finite.

# %%
vehicle = jt.VehicleParams.paper()
track = jt.Track.paper()
theta = float(track.cant(200.0))
R = 1.0 / float(track.curvature(200.0))
print(f"arc: R = {R:.1f} m, cant angle = {math.degrees(theta):.3f} deg, "
      f"track length = {float(track.length):.0f} m")
display(Image(filename=str(plots.plot_track(track, FIG / "01_figure2_track.png"))))

# %% [markdown]
# ## The passive run at 20 m/s (Figure 3 (a)-(e))
#
# The vehicle starts at rest on the straight (every spring at its 3000 N preload) and runs to
# the end of the arc (12 s). Shaded: transition and arc at the body C.G.

# %%
V = 20.0
t0 = time.perf_counter()
traj = jt.simulate(vehicle, track, V)
print(f"simulated {float(traj.t[-1]):.1f} s of travel in {time.perf_counter() - t0:.1f} s "
      f"(first call includes compilation), {int(traj.num_steps)} solver steps")
cols = traj.columns()
summary = traj.summary()
q = summary["quantities"]
paths = plots.plot_figure3(cols, FIG / "01_figure3")
display(Image(filename=str(paths[-1])))

# %%
print(f"{'quantity':34s} {'peak':>12s} {'at t [s]':>9s} {'steady':>12s}")
for name in ["guide_force_front_inner_N", "guide_force_front_outer_N",
             "guide_force_rear_inner_N", "guide_force_rear_outer_N",
             "yaw_rate_body_rad_s", "y_body_m", "running_tire_force_front_N",
             "running_tire_force_rear_N", "lat_accel_body_m_s2"]:
    e = q[name]
    print(f"{name:34s} {e['peak']:12.5g} {e['t_peak_s']:9.2f} {e['steady']:12.5g}")

# %% [markdown]
# ## Guide forces: why inner + outer = 2 F_p at each end
#
# The two guide units of one end (left L and right R) sit between the body and the *same* rail
# cross-section, whose offset $c$ from the body's tangent is the same on both sides. Subtract
# the lateral equations of the two beams: with $d = y_{eL} - y_{eR}$ (the beams moving apart),
# the spring forces give $F_L + F_R = 2F_p - K_g d - C_g\dot d$ and the tire forces
# $F_{tL} + F_{tR} = 2F_p + 2K_{gw} d + 2C_{gw}\dot d$; the body's motion, the rail offset and
# the inertial forcing all cancel, leaving
#
# $$m_e\ddot d = -(K_g + 2K_{gw})\,d - (C_g + 2C_{gw})\,\dot d .$$
#
# Nothing forces this "squeeze" mode, so from rest $d \equiv 0$ and at every instant
#
# $$F_\text{inner} + F_\text{outer} = 2 F_p \quad\text{(per end, while the springs are linear
# and all four tires of the end are in contact).}$$
#
# A lateral displacement or yaw of the body compresses one spring of an end by exactly what it
# extends the other: it moves force from one side to the other, never adds any. So "the front
# guide forces are larger than the rear ones on the same side" can hold on one side only. The
# sum departs from $2F_p$ only when a spring reaches its stop (`u_stop` = 15 mm) or a tire
# lifts off.

# %%
t = cols["t_s"]
F_p = float(vehicle.F_p)
fig, axes = plt.subplots(1, 2, figsize=(12, 3.6), layout="constrained")
for end, c in (("front", "tab:blue"), ("rear", "tab:green")):
    f_in, f_out = cols[f"guide_force_{end}_inner_N"], cols[f"guide_force_{end}_outer_N"]
    axes[0].plot(t, f_out - f_in, color=c, lw=1.5, label=end)
    axes[1].plot(t, f_in + f_out - 2 * F_p, color=c, lw=1.2, label=end)
    print(f"{end}: max |F_inner + F_outer - 2 F_p| over the run = "
          f"{np.max(np.abs(f_in + f_out - 2 * F_p)):.2g} N (of 2 F_p = {2 * F_p:.0f} N)")
axes[0].set_title("redistribution: $F_{outer} - F_{inner}$ per end")
axes[1].set_title("sum: $F_{inner} + F_{outer} - 2F_p$ per end (round-off)")
for ax in axes:
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("force [N]")
    ax.grid(alpha=0.4)
    ax.legend(fontsize=8)
save(fig, "01_guide_force_sums.png")
plt.show()

# %% [markdown]
# The sum is $2F_p$ to round-off, transients included; all the structure of Figure 3(a) is in
# the difference between the two sides.
#
# ## Front vs rear: the curving moment of the running tires
#
# The body runs on two rigid axles at $\pm l_r$. On a circle with the body on the tangent, the
# front tires slip at $-\kappa l_r$ and the rear tires at $+\kappa l_r$; their lateral forces
# form a yaw moment $-4K_\alpha\kappa l_r^2$ that turns the nose *out* of the curve. The guide
# units must balance it with a couple: the front outer and the rear inner units push harder
# (a diagonal pattern). The paper says the same in words: the running tires' forces and
# torques "balance the difference between the front and the rear guiding spring forces".

# %%
kappa = 1.0 / R
M_curving = -4 * float(vehicle.K_alpha) * kappa * float(vehicle.l_r) ** 2
st = {k: v["steady"] for k, v in q.items()}
l_x, l_r = float(vehicle.l_x), float(vehicle.l_r)
# inner = left (+y) for this left curve; a unit on side sigma pushes the body with -sigma F.
M_guide = -l_x * ((st["guide_force_front_inner_N"] - st["guide_force_front_outer_N"])
                  - (st["guide_force_rear_inner_N"] - st["guide_force_rear_outer_N"]))
M_tires = (2 * l_r * (st["running_tire_force_front_N"] - st["running_tire_force_rear_N"])
           + 2 * (st["running_tire_torque_front_N_m"] + st["running_tire_torque_rear_N_m"]))
print(f"rigid-axle curving moment -4 K_alpha kappa l_r^2 = {M_curving:9.1f} N m")
print(f"steady yaw moment of the running tires (model)  = {M_tires:9.1f} N m")
print(f"steady yaw moment of the four guide units       = {M_guide:9.1f} N m")
print(f"sum (must be ~0 on the steady arc)              = {M_guide + M_tires:9.2f} N m")
print(f"steady body yaw on the arc = {st['yaw_body_rad'] * 1e3:.4f} mrad, "
      f"slip angles front/rear = {st['slip_angle_front_rad'] * 1e3:.3f} / "
      f"{st['slip_angle_rear_rad'] * 1e3:.3f} mrad (kappa l_r = {kappa * l_r * 1e3:.3f} mrad)")

# %% [markdown]
# ## Inner vs outer: the balance speed
#
# On the steady arc the body needs the net lateral force $m_b(v^2\kappa\cos\theta - g\sin\theta)$
# towards the centre. With 3 deg cant it vanishes at the **balance speed**
# $v_0 = \sqrt{gR\tan\theta}$. Below $v_0$ gravity's in-plane component pulls the body inward
# and the inner guide units carry more (the paper's statement); above it the outer units do.
# At the paper's 20 m/s the vehicle is slightly *under*-canted, so in this model the net
# centripetal force loads the **outer** units (docs/model.md, section 10); the running tires'
# curving moment shifts load to the front outer and rear inner units on top of it, so at 20 m/s
# the front outer force exceeds the front inner while the rear pair is still (barely) inner
# larger: the scan below prints where each pair crosses. A net inward pull at 20 m/s, the
# paper's "inner larger", would need $\tan\theta > v^2/(gR)$, i.e. $\theta$ > 3.24 deg.

# %%
g = float(vehicle.g)
v0 = math.sqrt(g * R * math.tan(theta))
print(f"balance speed sqrt(g R tan theta) = {v0:.2f} m/s")
print(f"cant needed for 'inner larger' at 20 m/s: tan(theta) > v^2/(g R): theta > "
      f"{math.degrees(math.atan(V**2 / (g * R))):.2f} deg (have {math.degrees(theta):.2f} deg)")

# %% [markdown]
# The steady forces at several speeds: each run has the same duration, so one compiled
# simulation serves them all (the speed is a traced value). 10.5 s keeps the fastest run on
# the track (22 m/s x 10.5 s = 231 m < 240 m) and gives the slowest (12 m/s) 3 s on the arc.

# %%
T_SCAN = 10.5
rows = []
t0 = time.perf_counter()
for v in SCAN_SPEEDS:
    s = jt.simulate(vehicle, track, v, t1=T_SCAN).summary()["quantities"]
    rows.append([s[f"guide_force_{u}_N"]["steady"] for u in UNITS]
                + [s["lat_accel_body_m_s2"]["steady"]])
rows = np.array(rows)
print(f"{len(SCAN_SPEEDS)} runs in {time.perf_counter() - t0:.1f} s\n")
print(f"{'v [m/s]':>8s} " + " ".join(f"{u:>12s}" for u in UNITS)
      + f" {'a_y [m/s2]':>11s} {'analytic':>9s}")
for v, r in zip(SCAN_SPEEDS, rows, strict=True):
    a_an = v**2 / R * math.cos(theta) - g * math.sin(theta)
    print(f"{v:8.1f} " + " ".join(f"{x:12.1f}" for x in r[:4]) + f" {r[4]:11.4f} {a_an:9.4f}")

# %%
fig, ax = plt.subplots(figsize=(7.5, 4), layout="constrained")
for k, (u, c) in enumerate(zip(UNITS, plots.UNIT_COLORS, strict=True)):
    ax.plot(SCAN_SPEEDS, rows[:, k], "o-", color=c, label=u.replace("_", " "))
ax.axvline(v0, color="k", ls="--", lw=1, label=f"balance speed {v0:.2f} m/s")
ax.axhline(float(vehicle.F_p), color="0.5", ls=":", lw=1, label="preload")
ax.set_xlabel("speed v [m/s]")
ax.set_ylabel("steady guide spring force on the arc [N]")
ax.set_title("Steady guide forces vs speed (R = 720 m, 3 deg cant)")
ax.grid(alpha=0.4)
fig.legend(fontsize=8, loc="outside right upper")  # off the data
save(fig, "01_steady_forces_vs_speed.png")
plt.show()


def crossing(speeds, diff):
    """Speed [m/s] where ``diff`` (inner minus outer force) changes sign, linearly interpolated."""
    i = int(np.flatnonzero(np.diff(np.sign(diff)) != 0)[0])
    return speeds[i] - diff[i] * (speeds[i + 1] - speeds[i]) / (diff[i + 1] - diff[i])


sp = np.asarray(SCAN_SPEEDS)
v_front = crossing(sp, rows[:, 0] - rows[:, 1])
v_rear = crossing(sp, rows[:, 2] - rows[:, 3])
print(f"inner = outer: front pair at {v_front:.2f} m/s, rear pair at {v_rear:.2f} m/s "
      f"(balance speed {v0:.2f} m/s)")

# %% [markdown]
# Neither pair crosses at the balance speed itself: the net centripetal force vanishes there,
# but the running tires' curving moment (front outer and rear inner up, the diagonal pattern)
# adds to one end's inner-outer difference and takes from the other's, so the front pair
# crosses below the balance speed and the rear pair above it (the printed crossing speeds).
# Each end's pair sums to 6000 N.
#
# ## Contact margins of the guiding tires
#
# Each guiding tire is preloaded to $\delta_0 = F_p/(2K_{gw})$ = 4.69 mm; it loses contact
# (and the beam its guidance) when its deflection reaches zero. The deflection of the least
# loaded tire of each unit over time:

# %%
delta0 = float(vehicle.F_p) / (2 * float(vehicle.K_gw))
fig, ax = plt.subplots(figsize=(7.5, 4), layout="constrained")
for u, c in zip(UNITS, plots.UNIT_COLORS, strict=True):
    ax.plot(t, cols[f"guide_tire_deflection_{u}_min_m"] * 1e3, color=c, lw=1.4,
            label=u.replace("_", " "))
ax.axhline(delta0 * 1e3, color="k", ls="--", lw=1, label=f"static {delta0 * 1e3:.2f} mm")
ax.axhspan(-0.5, 0.0, color="0.8", label="no contact (deflection < 0)")
ax.set_ylim(-0.5, None)
ax.set_xlabel("time t [s]")
ax.set_ylabel("min guiding-tire deflection of the unit [mm]")
ax.set_title("Contact margin of the guiding tires, passive run at 20 m/s")
ax.grid(alpha=0.4)
ax.legend(fontsize=8, ncol=3)
save(fig, "01_contact_margins.png")
plt.show()
c = summary["contact"]
worst = min(UNITS, key=lambda u: cols[f"guide_tire_deflection_{u}_min_m"].min())
print(f"minimum guiding-tire deflection: {c['min_guide_tire_deflection_m'] * 1e3:.3f} mm "
      f"({worst}), i.e. {c['min_guide_tire_deflection_m'] / delta0:.0%} of the static "
      f"{delta0 * 1e3:.2f} mm; contact lost: {c['contact_lost']}")

# %% [markdown]
# ## Steady-curve balance
#
# On the arc, with the vehicle settled, the felt (accelerometer) lateral acceleration at the
# C.G. must equal the uncompensated acceleration $v^2/R\,\cos\theta - g\sin\theta$ (exact
# projection onto the canted track plane); the small-angle form $v^2/R - g\theta$ is shown for
# comparison: the two terms nearly cancel at 20 m/s, so the small-angle error is visible.

# %%
a_sim = q["lat_accel_body_m_s2"]["steady"]
a_exact = V**2 / R * math.cos(theta) - g * math.sin(theta)
a_small = V**2 / R - g * theta
print(f"simulated steady lateral acceleration      = {a_sim:.6f} m/s^2 "
      f"(std over the window {q['lat_accel_body_m_s2']['steady_std']:.1e})")
print(f"v^2/R cos(theta) - g sin(theta)            = {a_exact:.6f} m/s^2")
print(f"relative difference                        = {abs(a_sim - a_exact) / abs(a_exact):.1e}")
print(f"small-angle v^2/R - g theta (for contrast) = {a_small:.6f} m/s^2")
assert abs(a_sim - a_exact) < 1e-4 * abs(a_exact) + 1e-7

# %% [markdown]
# ## What this notebook found
#
# * The guide forces of each end sum to $2F_p$ = 6000 N at every instant (round-off), so
#   inner/outer and front/rear differences are a redistribution, set by two effects: the net
#   centripetal force (sign flips at the balance speed, 19.24 m/s) and the running tires'
#   curving moment $-4K_\alpha\kappa l_r^2$ (diagonal pattern: front outer and rear inner up).
# * At the paper's 20 m/s and 3 deg the steady front **outer** force is larger than the front
#   inner (the rear pair is still slightly inner-larger: it crosses just above 20 m/s), which
#   contradicts the paper's "inner larger" for the front units; a net inward pull at 20 m/s
#   would need a cant angle above 3.24 deg.
# * The guiding tires keep a large contact margin at 20 m/s (see the printed minimum).
# * The simulated steady lateral acceleration matches $v^2/R\cos\theta - g\sin\theta$.
