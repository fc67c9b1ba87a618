"""VehicleParams: appendix values, assumptions, TOML loading and its error messages."""

import math
import tomllib
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.params import FIELDS, unit_key, units


def test_appendix_values():
    p = jt.VehicleParams.paper()
    appendix = dict(m_b=6600, J_bz=30500, m_e=25, J_ez=2.6, K_gw=320e3, C_gw=6400, F_p=3000,
                    h_c=0.83, K_alpha=46e3, K_alpha_p=40e3, l_g=0.4, l_e=0.06, l_x=2.025)
    for k, v in appendix.items():
        assert float(getattr(p, k)) == v, k
        assert not FIELDS[k].assumed
    assumed = {a["name"] for a in jt.assumptions()}
    assert {"K_g", "C_g", "u_stop", "K_stop", "l_r"} <= assumed
    assert all("ASSUMPTION" in a["reason"] for a in jt.assumptions())


def test_leaves_are_float64_arrays_and_differentiable():
    p = jt.VehicleParams.paper()
    leaves = jax.tree.leaves(p)
    assert len(leaves) == len(FIELDS) and all(x.dtype == jnp.float64 for x in leaves)
    g = jax.grad(lambda q: q.K_g * q.l_x**2)(p)
    assert float(g.K_g) == pytest.approx(2.025**2) and float(g.m_b) == 0.0


def test_toml_round_trip(tmp_path):
    p = jt.VehicleParams.paper().replace(K_g=300e3)
    f = tmp_path / "v.toml"
    f.write_text(p.to_toml())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the written file uses the current keys
        q = jt.VehicleParams.from_toml(f)
    assert q.as_floats() == p.as_floats()


def test_toml_keys_are_the_api_names_and_units_are_stated_once(tmp_path):
    """Issue 12 item 3: the file's keys are the field names of the API, --param and
    summary.json; each unit is written once, in the [units] table, and equals FIELDS'."""
    text = jt.VehicleParams.paper().to_toml()
    data = tomllib.loads(text)
    assert set(data) - {"units"} == set(FIELDS) == set(jt.VehicleParams.paper().as_floats())
    assert data["units"] == {n: f.unit for n, f in FIELDS.items()} == units()
    for n, f in FIELDS.items():  # once: the unit string appears only in the [units] table
        assert f'{n} = "{f.unit}"' in text
    assert "_N_per_m" not in text


def test_toml_partial_with_base(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text('base = "paper"\nK_g = 200e3\nm_b = 7000\n[units]\nK_g = "N/m"\n')
    q = jt.VehicleParams.from_toml(f)
    assert float(q.K_g) == 200e3 and float(q.m_b) == 7000 and float(q.J_bz) == 30500


def test_old_unit_tagged_keys_still_read_with_a_warning_naming_the_new_key(tmp_path):
    f = tmp_path / "old.toml"
    f.write_text('base = "paper"\nK_g_N_per_m = 200e3\nm_b = 7000\n')
    with pytest.warns(FutureWarning, match=r"'K_g_N_per_m' is the old unit-tagged name of "
                                           r"'K_g': write K_g = 200000.0"):
        q = jt.VehicleParams.from_toml(f)
    assert float(q.K_g) == 200e3 and float(q.m_b) == 7000
    f.write_text('base = "paper"\nK_g_N_per_m = 200e3\nK_g = 210e3\n')
    with pytest.raises(ValueError, match=r"'K_g' is given twice"):
        jt.VehicleParams.from_toml(f)


@pytest.mark.parametrize("text, match", [
    ('base = "paper"\nKg = 200e3\n',
     r"unknown key 'Kg' \(did you mean 'K_g'\?\); known keys: m_b, J_bz"),
    ('base = "paper"\nK_gx = 200e3\n', r"unknown key 'K_gx' \(did you mean 'K_g'"),
    ('base = "paper"\nm_b = -5\n', r"m_b = -5.0 kg must be positive"),
    ('base = "paper"\nJ_bz = nan\n', r"J_bz = nan kg\*m\^2 is not finite"),
    ('base = "paper"\nl_x = "long"\n', r"l_x must be a number in m"),
    ('base = "paper"\nK_gw = 0\n', r"K_gw = 0.0 N/m must be positive"),
    ('m_b = 6600\n', r"missing key 'J_bz' \(yaw inertia of the vehicle body, kg\*m\^2\)"),
    ('base = "other"\n', r"'base' must be"),
    ('base = "paper"\nK_g = 240\n[units]\nK_g = "kN/m"\n',
     r"units.K_g = 'kN/m', but jaxtrack reads K_g in 'N/m' \(SI\)"),
    ('base = "paper"\n[units]\nmass = "kg"\n', r"units.mass: no such field"),
])
def test_toml_errors_name_field_value_unit(tmp_path, text, match):
    f = tmp_path / "v.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        jt.VehicleParams.from_toml(f)


def test_constructor_checks():
    with pytest.raises(ValueError, match=r"l_g = -0.4 m must be positive"):
        jt.VehicleParams(l_g=-0.4)
    with pytest.raises(ValueError, match=r"F_p = nan N is not finite"):
        jt.VehicleParams(F_p=math.nan)
    with pytest.raises(ValueError, match="has no field 'Kg'"):
        jt.VehicleParams.paper().replace(Kg=1.0)
    # arrays (grids) are checked element by element
    with pytest.raises(ValueError, match=r"K_g = -1.0 N/m"):
        jt.VehicleParams(K_g=np.array([1e5, -1.0]))


def test_every_field_has_a_distinct_unit_tagged_csv_name():
    keys = [unit_key(n) for n in FIELDS]
    assert len(set(keys)) == len(keys) and unit_key("K_g") == "K_g_N_per_m"


def test_identified_preset_matches_the_identification_output():
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parents[1] / "tuning" / "identified.json").read_text())
    p = jt.VehicleParams.identified()
    assert float(p.K_g) == pytest.approx(data["vehicle"]["K_g_N_per_m"], rel=1e-12)
    assert float(p.C_g) == pytest.approx(data["vehicle"]["C_g_N_s_per_m"], rel=1e-12)
    assert float(p.m_b) == 6600.0


def test_repr_shows_values_with_units_and_survives_tracing():
    """Issue 12 item 3: repr shows each field's value and unit (was ``m_b=f64[]``); a grid
    shows its shape and range; under jit/vmap it names the type instead of failing."""
    p = jt.VehicleParams.paper()
    text = repr(p)
    for name, meta in FIELDS.items():  # every field, its value (as from_toml reads it), its unit
        assert f"{name}={float(getattr(p, name)):.6g} {meta.unit}" in text, name
    assert str(p) == text
    grid = repr(p.replace(K_g=np.linspace(150e3, 300e3, 7)))
    assert "K_g=float64[7] 150000..300000 N/m" in grid
    seen = []
    jax.jit(lambda q: seen.append(repr(q)) or q.m_b)(p)
    assert "m_b=float64[] (traced) kg" in seen[0]
    c = repr(jt.paper_controller())
    assert "K=float64[4, 4]" in c and "[y_b, dy_b, phi_b, dphi_b]" in c and "u_max=inf N" in c
