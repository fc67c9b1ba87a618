"""VehicleParams: appendix values, assumptions, TOML loading and its error messages."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtrack as jt
from jaxtrack.model.params import FIELDS, toml_key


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
    q = jt.VehicleParams.from_toml(f)
    assert q.as_floats() == p.as_floats()


def test_toml_partial_with_base(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text('base = "paper"\nK_g_N_per_m = 200e3\nm_b_kg = 7000\n')
    q = jt.VehicleParams.from_toml(f)
    assert float(q.K_g) == 200e3 and float(q.m_b) == 7000 and float(q.J_bz) == 30500


@pytest.mark.parametrize("text, match", [
    ('base = "paper"\nK_g = 200e3\n', r"unknown key 'K_g' \(did you mean 'K_g_N_per_m'"),
    ('base = "paper"\nm_b_kg = -5\n', r"m_b = -5.0 kg must be positive"),
    ('base = "paper"\nJ_bz_kg_m2 = nan\n', r"J_bz = nan kg\*m\^2 is not finite"),
    ('base = "paper"\nl_x_m = "long"\n', r"l_x_m must be a number in m"),
    ('base = "paper"\nK_gw_N_per_m = 0\n', r"K_gw = 0.0 N/m must be positive"),
    ('m_b_kg = 6600\n', r"missing key 'J_bz_kg_m2' \(yaw inertia of the vehicle body, kg\*m\^2\)"),
    ('base = "other"\n', r"'base' must be"),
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


def test_every_field_has_a_unit_tagged_key():
    keys = [toml_key(n) for n in FIELDS]
    assert len(set(keys)) == len(keys)


def test_identified_preset_matches_the_identification_output():
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parents[1] / "tuning" / "identified.json").read_text())
    p = jt.VehicleParams.identified()
    assert float(p.K_g) == pytest.approx(data["vehicle"]["K_g_N_per_m"], rel=1e-12)
    assert float(p.C_g) == pytest.approx(data["vehicle"]["C_g_N_s_per_m"], rel=1e-12)
    assert float(p.m_b) == 6600.0
