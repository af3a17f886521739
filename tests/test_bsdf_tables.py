"""The albedo tables of rtcore.bsdf (issue 20, must-show 1): what they hold is the integral
they name, and energy-preserved lobes conserve a white furnace's energy within 1%.

The checks integrate by another method than the tables were built with: a Gauss-Legendre
grid over outgoing directions (cos theta, phi) of the BSDF itself, at points between the
tables' grid points (so the interpolation is tested too).
"""

import numpy as np
import pytest

from rtcore import bsdf
from rtcore.bsdf import energy, fresnel, ggx, tables


def hemisphere(n=400):
    """Outgoing directions (M, 3) over the upper hemisphere and their quadrature weights (M,)."""
    x, w = np.polynomial.legendre.leggauss(n)
    cos, wc = 0.5 * (x + 1.0), 0.5 * w
    phi = (np.arange(n) + 0.5) / n * 2 * np.pi
    c, p = np.meshgrid(cos, phi, indexing="ij")
    s = np.sqrt(1 - c * c)
    wo = np.stack([s * np.cos(p), s * np.sin(p), c], axis=-1).reshape(-1, 3)
    return wo, (np.repeat(wc, n) * 2 * np.pi / n)


def reflected(rough, mu, fresnel_of_cos=None, n=400):
    """``∫ f cos dwo`` of the GGX BRDF (times ``fresnel_of_cos(cos_HI)``) for one view cosine."""
    wo, w = hemisphere(n)
    wi = np.array([np.sqrt(1 - mu * mu), 0.0, mu])
    alpha = rough * rough
    value = ggx.eval_reflection(alpha, alpha, np.broadcast_to(wi, wo.shape), wo)
    if fresnel_of_cos is not None:
        H = wo + wi
        H /= np.linalg.norm(H, axis=1, keepdims=True)
        value = value * fresnel_of_cos(H @ wi)
    return float(value @ w)


CELLS = [(r, m) for r in (0.31, 0.47, 0.66, 0.83, 1.0) for m in (0.13, 0.37, 0.58, 0.81, 0.97)]


@pytest.mark.parametrize("rough, mu", CELLS)
def test_white_furnace_of_the_energy_preserved_ggx_within_1_percent(rough, mu):
    E = tables.lookup("ggx_E", rough, mu)
    energy_out = reflected(rough, mu) / E     # Cycles' energy_scale = 1 / E
    assert abs(energy_out - 1.0) < 0.01, (rough, mu, energy_out)


#: IORs on the glass tables' z axis (z = 5/15 .. 9/15: 1.25, 1.381, 1.557, 1.795, 2.125)
GRID_IORS = [float(tables.ior_of_z(k / 15)) for k in range(5, 10)]


def _glass_furnace(rough, mu, ior):
    """Energy out of a white furnace of the preserved glass (reflection plus refraction), outside
    and inside: the BSDF integrated directly over its visible normals, over the table's E."""
    out = []
    for eta, name in ((ior, "ggx_glass_E"), (1.0 / ior, "ggx_glass_inv_E")):
        E = tables.lookup(name, rough, mu, tables.z_of_ior(ior))
        out.append(tables.glass_albedo(np.array([rough]), np.array([mu]), np.array([eta]), n=96)[0] / E)
    return out


@pytest.mark.parametrize("rough, mu", CELLS[::3])
@pytest.mark.parametrize("ior", GRID_IORS[::2])
def test_white_furnace_of_the_energy_preserved_glass_within_1_percent(rough, mu, ior):
    for energy_out in _glass_furnace(rough, mu, ior):
        assert abs(energy_out - 1.0) < 0.01, (rough, mu, ior, energy_out)


def test_glass_between_the_tables_iors_is_cycles_interpolation():
    """Between the 16 IORs of Cycles' glass tables the linear interpolation is Cycles' too: the
    furnace measured 1.12% off at worst (roughness 1, normal incidence, inside IOR 1.45)."""
    worst = max(abs(e - 1.0) for ior in (1.33, 1.45, 1.5, 2.2) for r, m in CELLS[::3] for e in _glass_furnace(r, m, ior))
    assert worst < 0.0115, worst


def test_the_average_albedo_is_the_cosine_weighted_mean():
    for rough in (0.3, 0.6, 1.0):
        x, w = np.polynomial.legendre.leggauss(24)
        mu = 0.5 * (x + 1)
        mean = sum(2 * m * wk * 0.5 * tables.lookup("ggx_E", rough, m) for m, wk in zip(mu, w))
        assert abs(mean - tables.lookup("ggx_Eavg", rough)) < 2e-3


@pytest.mark.parametrize("rough, mu", CELLS[::2])
def test_the_schlick_tables_hold_the_fresnel_mix_of_visible_normals(rough, mu):
    """s = E[factor(cos_HI)] over visible normals reflected above the surface (Cycles' definition):
    checked against the BRDF integral's Fresnel-weighted share at low masking (it is not the
    same integral, so only the order of magnitude is compared) and exactly against a finer grid."""
    eta = 1.5
    s = tables.lookup("ggx_gen_schlick_ior_s", rough, mu, tables.z_of_ior(eta))
    fine = tables.schlick_mix(np.array([rough]), np.array([mu]),
                              lambda c, cells: fresnel.schlick_ior_factor(c, eta), n=160)[0]
    assert abs(s - fine) < 4e-3
    share = reflected(rough, mu, lambda c: fresnel.schlick_ior_factor(c, eta)) / reflected(rough, mu)
    assert abs(s - share) < 0.05


def test_a_few_values_agree_with_the_tables_cycles_ships():
    """Cycles' table_ggx_E (intern/cycles/scene/shader.tables), rows mu = 1e-4 (read at 0) and 1/31,
    roughness 1/31 .. 5/31: our integral to 2e-4."""
    rough = np.arange(1, 6) / 31
    cycles = {0.0: [0.980405, 0.994967, 0.997749, 0.998725, 0.999173],
              1 / 31: [0.999451, 0.990086, 0.954714, 0.911203, 0.891678]}
    for mu, expected in cycles.items():
        ours = tables.lookup("ggx_E", rough, np.full(5, mu))
        np.testing.assert_allclose(ours, expected, atol=2e-4)


@pytest.mark.parametrize("rough", [0.3, 0.5, 0.8, 1.0])
@pytest.mark.parametrize("mu", [0.2, 0.5, 0.9])
def test_white_furnace_of_the_layered_default_principled_within_1_percent(rough, mu):
    """A white Principled BSDF (specular layer over diffuse): the diffuse weight the layering
    leaves plus the specular lobe's own energy (integrated: the preserved GGX with the
    generalized Schlick Fresnel on the real curve of IOR 1.5) is all the light."""
    p = bsdf.PrincipledInputs(1, base_color=(1.0, 1.0, 1.0), roughness=rough)
    closures = bsdf.principled(p, np.array([mu]))
    spec = next(lobe for lobe in closures.lobes if lobe.kind == "reflection")
    f0 = spec.params["f0"][0, 0]
    F = lambda c: f0 + (1 - f0) * fresnel.schlick_ior_factor(c, 1.5)  # noqa: E731
    specular = spec.weight[0, 0] * reflected(rough, mu, F) / tables.lookup("ggx_E", rough, mu)
    total = closures.diffuse_color[0, 0] + specular
    assert abs(total - 1.0) < 0.01, (rough, mu, total, closures.diffuse_color[0, 0], specular)


def test_lookup_interpolates_linearly_like_cycles():
    t = tables.tables()["ggx_E"]
    assert tables.lookup("ggx_E", 0.0, 0.0) == pytest.approx(t[0, 0])
    assert tables.lookup("ggx_E", 1.0, 1.0) == pytest.approx(t[-1, -1])
    half = tables.lookup("ggx_E", 0.5 / 31, 0.0)
    assert half == pytest.approx(0.5 * (t[0, 0] + t[0, 1]))


def test_darkening_is_one_for_white_and_below_for_colour():
    rough, mu = np.array([0.5, 0.5]), np.array([0.7, 0.7])
    d = energy.darkening(rough, mu, np.array([[1.0, 1.0, 1.0], [0.5, 0.5, 0.5]]))
    assert d[0] == pytest.approx(np.ones(3))
    assert (d[1] < 1).all() and (d[1] > tables.lookup("ggx_E", 0.5, 0.7)).all()


def test_the_sheen_table_is_read_as_cycles_reads_it_and_darkens_the_layers_below():
    """Cycles' sheen albedo (measured, bench/sheen_albedo.py; its own check against Cycles off the
    nodes: tests/blender/test_principled_cycles.py's sheen cases): 32 × 32 in [0, 1], node values
    read back at the nodes, the roughness clamped at 1e-3, the measurements it was made from
    reconstructed; a Principled of base colour 0 has DiffCol = weight · tint · albedo and its
    diffuse under the sheen is darkened by 1 − max(weight · tint · albedo)."""
    from bench.sheen_albedo import table_from

    with np.load(tables.SHEEN_PATH) as data:
        stored, measured = data["sheen_albedo"].astype(np.float64), data["measured"].astype(np.float64)
    assert stored.shape == (32, 32) and stored.min() > -1e-4 and stored.max() < 1.0
    np.testing.assert_allclose(table_from(measured), stored, atol=1e-6)
    nodes = np.arange(32) / 31
    r, mu = np.meshgrid(nodes[1:], nodes, indexing="ij")
    np.testing.assert_allclose(energy.sheen_albedo(r.ravel(), mu.ravel()),
                               np.where(stored[1:] < 1e-5, 0.0, np.clip(stored[1:], 0, 1)).ravel(), atol=1e-6)
    np.testing.assert_array_equal(energy.sheen_albedo(np.zeros(3), np.full(3, 0.4)),
                                  energy.sheen_albedo(np.full(3, 1e-3), np.full(3, 0.4)))
    mu = np.linspace(0.05, 1.0, 9)
    tint = np.array([0.9, 0.6, 0.3])
    black = bsdf.principled(bsdf.PrincipledInputs(9, base_color=(0, 0, 0), sheen_weight=0.7, sheen_tint=tint,
                                                  sheen_roughness=0.45, specular_ior_level=0.0), mu)
    albedo = energy.sheen_albedo(np.full(9, 0.45), mu)
    np.testing.assert_allclose(black.diffuse_color, 0.7 * tint * albedo[:, None], atol=1e-12)
    white = bsdf.principled(bsdf.PrincipledInputs(9, base_color=(1, 1, 1), sheen_weight=0.7, sheen_tint=tint,
                                                  sheen_roughness=0.45, specular_ior_level=0.0), mu)
    np.testing.assert_allclose(white.diffuse_color - black.diffuse_color,
                               np.repeat((1 - 0.7 * 0.9 * albedo)[:, None], 3, axis=1), atol=1e-12)
