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
# # 7. Identifying the vehicle from a test run
#
# The paper validates its model against field tests (its Figures 7 and 8) whose data are not
# published, and the parameters that matter most for the guide loads (guide-spring stiffness
# $K_g$ and damping $C_g$, running-tire cornering stiffness $K_\alpha$) are the ones nobody
# prints. Here a synthetic field test stands in for the measured run: a hidden vehicle runs
# over irregular rails, on a track smoothed differently from the track file, at a speed that
# varies by $\pm 5\,\%$, sampled at 200 Hz with noisy, biased sensors
# (`jaxtrack.studies.fieldtest`, docs/identification.md). The fit knows only what a test
# records: the design track file, the rail survey with its stated accuracy (0.02 mm per
# sample: the loader Wiener-smooths the survey, `jaxtrack.denoise_survey`) and the run's
# speed history (which it follows in constant-speed pieces).
#
# We fit $K_g$, $C_g$, $K_\alpha$ and the sensor biases by Levenberg-Marquardt through the
# rollout (`tuning.fit.identify`, what `jaxtrack identify` runs), look at the residuals, ask
# what the data cannot tell (the stop stiffness $K_{stop}$ on a run that never reaches the
# stop), and check the error bars' coverage over seeds.

# %%
import os

QUICK = os.environ.get("JAXTRACK_NB_QUICK", "0") == "1"
SPEEDS = (15.0,) if QUICK else (12.0, 20.0)
SEEDS = 0 if QUICK else 20  # coverage study (full mode only)
print("quick mode" if QUICK else "full mode", f"- runs at {SPEEDS} m/s, {SEEDS} coverage seeds")

# %%
import sys
from pathlib import Path

import numpy as np
from IPython.display import Image, display

import jaxtrack as jt
from jaxtrack.cli.identify import format_table
from jaxtrack.plots.identify import plot_all
from jaxtrack.studies import fieldtest
from jaxtrack.studies.measured import load_run
from tuning import fit as idfit

FIG = Path("figures")
FIG.mkdir(exist_ok=True)
DATA = FIG / "07_fieldtest"

# %% [markdown]
# ## 1. The measured runs
#
# `field_run` writes each run as a measured-run CSV (time, odometer station, four channels)
# with its conditions TOML (track file, speed history) and, separately, the hidden truth.
# We read them back with the loader a user's data go through.

# %%
made = [fieldtest.field_run(DATA, seed=3, v0=v) for v in SPEEDS]
runs = [load_run(m["csv"]) for m in made]
hidden = made[0]["truth"]["hidden"]
print("hidden:", {k: f"{v:.4g} {jt.FIELDS[k].unit}" for k, v in hidden.items()})
for r, m in zip(runs, made, strict=True):
    print(f"{r.name}: {len(r.time)} samples over {r.time[-1]:.2f} s, model speed "
          f"{r.speed:.3f} m/s (pieces {np.round(m['truth']['piece_speeds_m_s'], 2)}), "
          f"channels {list(r.channels)}")
print(open(made[0]["csv"]).readline().strip())

# %% [markdown]
# ## 2. The fit
#
# Four physical unknowns: $K_g$, $C_g$, $K_\alpha$ and $K_{stop}$ (the stop stiffness, which
# these runs never engage), plus a bias per channel and run. The progress lines are the
# Levenberg-Marquardt steps.

# %%
rep = idfit.identify(runs, "K_g,C_g,K_alpha,K_stop", fit_bias=True, progress=sys.stdout)
print(format_table(rep))
print("HAC bandwidths [samples]:", np.round(rep["bandwidths"], 1),
      f"critical value {rep['critical_value']:.3f}")
for k in ("K_g", "C_g", "K_alpha"):
    lo, hi = rep["ci95"][k]
    print(f"{k}: hidden {hidden[k]:.5g} inside the 95 % interval: {lo <= hidden[k] <= hi}; "
          f"se / iid se = {rep['se'][k] / rep['se_iid'][k]:.2f} (HAC part "
          f"{rep['se_hac'][k] / rep['se'][k]:.2f}, survey part "
          f"{rep['se_survey'][k] / rep['se'][k]:.2f} of it, in quadrature)")

# %% [markdown]
# $K_{stop}$ is reported as not identified with an infinite standard error: its Jacobian
# column is zero because no guide spring reaches its stop on these runs. The reported
# standard errors are the HAC ones (the residuals are coloured: the survey's remaining error,
# the smoothing and the speed steps drive them, as the diagnostics show) plus the rail
# survey's error propagated by draws through the fit (`tuning.fit.survey_covariance`): an
# error in the model's input, correlated over the rails' longest wavelengths, which no HAC
# bandwidth of one run resolves.

# %%
paths = plot_all(rep, FIG)
for p in paths:
    display(Image(str(p)))

# %% [markdown]
# ## 3. The fitted vehicle as a file
#
# The result is a vehicle TOML that `jaxtrack simulate --vehicle` reads.

# %%
toml = FIG / "07_identified_vehicle.toml"
jt.write_text(toml, rep["vehicle"].to_toml())
back = jt.VehicleParams.from_toml(toml)
print({k: float(getattr(back, k)) for k in ("K_g", "C_g", "K_alpha")})

# %% [markdown]
# ## 4. Coverage over seeds (full mode)
#
# Each seed draws new rails, noise, biases and speed-variation phase; the fit's 95 % intervals
# (HAC plus the survey's error, with the fixed-b critical value) should contain the hidden
# values in about 95 % of the fits, with a binomial spread of $\sqrt{n\,0.95\,0.05}$. The
# track's smoothing window is fitted too (a wrong window biases $K_g$). The HAC part alone
# is printed beside it (docs/identification.md, section 6, says what each part covers).

# %%
if SEEDS:
    cov = idfit.coverage_study(range(100, 100 + SEEDS), speeds=(15.0,), fit_smoothing=True)
    print(f"{cov['n']} fits: expected {cov['expected']:.1f} +- {cov['binomial_sd']:.1f}")
    for k in cov["fit"]:
        print(f"  {k}: HAC + survey {cov['hac'][k]} / {cov['n']}, HAC alone "
              f"{cov['hac_only'][k]} / {cov['n']}, i.i.d. {cov['iid'][k]} / {cov['n']}")
else:
    print("quick mode: coverage study skipped (tests/test_fit.py runs it in the slow tier)")
