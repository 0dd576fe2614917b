"""Physics of the doublet ray tracer: analytic limits, ledger, symmetry, robustness, bad input."""

from pathlib import Path
import math

import numpy as np
import pytest

from sintercal.config.loader import load_material
from sintercal.errors import ConfigError, InputError
from sintercal.optics import DoubletOptics, doublet_geometry, enlarged_diameter_ratio, sweep_absorption, trace_doublet
from sintercal.optics import kernels

MATERIALS = Path(__file__).resolve().parents[1] / "config" / "materials"


@pytest.fixture(scope="module")
def pa12():
    return DoubletOptics.from_material(load_material("pa12", MATERIALS))


@pytest.fixture(scope="module")
def ps():
    return DoubletOptics.from_material(load_material("ps", MATERIALS))


def test_material_parameters_and_miss_limit(pa12, ps):
    assert pa12.radius_m == 125e-6 and pa12.refractive_index == 1.525 and pa12.angle_deg == 30.0
    assert pa12.miss_overlap_ratio == pytest.approx(-0.12)
    assert ps.miss_overlap_ratio == pytest.approx(-1 / 3)


@pytest.mark.parametrize("l", [0.0, 0.1, 0.37, 0.5, 0.9, 0.999])
def test_enlarged_diameter_conserves_volume(l):
    x = enlarged_diameter_ratio(l)
    # 2V(d') - V_lens(d', L) = 2V(D0)  <=>  2x^3 + 3 l x^2 - l^3 - 4 = 0 (units of D0)
    assert 2 * x**3 + 3 * l * x**2 - l**3 - 4 == pytest.approx(0.0, abs=1e-12)
    assert x >= 1.0


def test_enlarged_diameter_limits():
    assert enlarged_diameter_ratio(0.0) == pytest.approx(2 ** (1 / 3), rel=1e-14)
    assert enlarged_diameter_ratio(1.0) == 1.0 and enlarged_diameter_ratio(1.5) == 1.0
    g = doublet_geometry(0.3, 125e-6)
    assert g.centre_distance_m == pytest.approx(175e-6) and g.overlap_m == pytest.approx(75e-6)
    assert np.allclose(g.centres[:, 2], g.sphere_radius_m)  # both rest on the mirror


def test_fresnel_normal_incidence_and_critical_angle():
    n = 1.525
    r0, ct = kernels.fresnel_unpolarised(1.0, 1.0, n)
    assert r0 == pytest.approx(((n - 1) / (n + 1)) ** 2, rel=1e-14) and ct == 1.0
    assert kernels.fresnel_unpolarised(1.0, n, 1.0)[0] == pytest.approx(r0, rel=1e-14)  # reciprocity
    theta_c = math.asin(1.0 / n)
    for dt in (-1e-12, 0.0, 1e-12):
        refl, cos_t = kernels.fresnel_unpolarised(math.cos(theta_c + dt), n, 1.0)
        assert math.isfinite(refl) and math.isfinite(cos_t) and 0.0 <= refl <= 1.0
        assert refl > 0.9999
    assert kernels.fresnel_unpolarised(math.cos(theta_c + 1e-3), n, 1.0) == (1.0, 0.0)  # TIR
    assert kernels.fresnel_unpolarised(0.0, 1.0, n)[0] == 1.0  # grazing from air: all reflected


@pytest.mark.parametrize("method", ["exact", "marching"])
def test_beam_misses_when_gap_exceeds_spot(pa12, ps, method):
    for optics in (pa12, ps):
        for r in (optics.miss_overlap_ratio, -0.5, -1.0):
            res = trace_doublet(r, optics, 3000, seed=1, method=method)
            assert res.e_abs_particle1 == 0.0 and res.e_abs_particle2 == 0.0
            assert res.escaped == pytest.approx(1.0, abs=1e-12)


def test_pa12_plateau_is_one_minus_normal_reflectance(pa12):
    n = pa12.refractive_index
    plateau = 1.0 - ((n - 1) / (n + 1)) ** 2
    assert plateau == pytest.approx(0.9568, abs=5e-5)
    for r in (0.6, 0.8, 1.0):
        res = trace_doublet(r, pa12, 10_000, seed=2)
        assert abs(res.e_abs_total - plateau) < 1e-3, (r, res.e_abs_total)


@pytest.mark.parametrize("method", ["exact", "marching"])
def test_full_overlap_is_symmetric_and_large_overlap_rejected(pa12, ps, method):
    for optics in (pa12, ps):
        res = trace_doublet(1.0, optics, 5000, seed=3, method=method)
        assert res.e_abs_particle1 == res.e_abs_particle2
    for bad in (1.0000001, 1.5, -1.0000001, -3.0, float("nan"), "x"):
        with pytest.raises(InputError, match="overlap_ratio"):
            trace_doublet(bad, pa12, 10)


@pytest.mark.parametrize("method", ["exact", "marching"])
def test_energy_ledger_closes(pa12, ps, method):
    for optics in (pa12, ps):
        for r in (-0.2, -0.05, 0.0, 0.02, 0.3, 1.0):
            res = trace_doublet(r, optics, 4000, seed=4, method=method)
            assert res.ledger_error < 1e-12
            assert res.diagnostics["anomalies"] == 0 and res.diagnostics["stack_overflows"] == 0
            assert res.diagnostics["event_cap_hits"] == 0
            assert 0.0 <= res.cut_off < 0.01 and res.cut_off_inside <= res.e_abs_total


def test_ray_past_the_event_cap_books_itself_and_its_pending_branches_as_cut_off():
    """The ledger closes for a ray stopped at the event cap: its energy and every queued branch's go
    to the cut-off of air, none is lost or counted twice, and the cap hit is counted."""
    stack = np.zeros((8, 9))
    p, k = np.zeros(3), np.array([0.0, 0.0, 1.0])
    top = 0
    for e in (0.25, 0.125, 0.0625):
        top, ok = kernels._push(stack, top, p, k, e, False, 0.0)
        assert ok
    acc, diag = np.zeros(5), np.zeros(kernels.N_DIAG, dtype=np.int64)
    kernels._cut_at_event_cap(0.5, stack, top, acc, diag)
    assert acc[kernels.CUT_AIR] == 0.5 + 0.25 + 0.125 + 0.0625 and acc.sum() == acc[kernels.CUT_AIR]
    assert diag[2] == 1 and diag.sum() == 1  # event_cap_hits


def test_exact_tangency_has_no_nan(pa12, ps):
    for optics in (pa12, ps):
        res = trace_doublet(0.0, optics, 10_000, seed=5)
        vals = [res.e_abs_particle1, res.e_abs_particle2, res.escaped, res.cut_off, res.std_error]
        assert all(math.isfinite(v) for v in vals)
        assert res.diagnostics["anomalies"] == 0
    # the central ray passes exactly through the contact point, tangent to both spheres
    g = doublet_geometry(0.0, pa12.radius_m, 30.0)
    start = g.seed_points(np.zeros((1, 2)))
    out, diag = kernels.trace_rays(start, g.direction, np.ones(1), g.centres, g.sphere_radius_m, 1.525, 33500.0,
                                   1e-6, kernels.METHOD_EXACT, 0.0, g.box)
    assert np.all(np.isfinite(out)) and diag[0] == 0
    assert out[0, :4].sum() == pytest.approx(1.0, abs=1e-14)


def test_exact_mode_converged_when_rays_doubled(pa12, ps):
    for optics in (pa12, ps):
        sw = sweep_absorption(optics, [optics.miss_overlap_ratio / 2, 0.0, 0.05, 0.3, 1.0], n_rays=10_000, seed=6)
        assert np.nanmax(sw.change_on_doubling) < 0.002, sw.change_on_doubling
        assert sw.converged


def test_same_seed_is_bit_identical(ps):
    for method, sampling in (("exact", "random"), ("exact", "sobol"), ("marching", "random")):
        a = trace_doublet(0.05, ps, 3000, seed=11, method=method, sampling=sampling)
        b = trace_doublet(0.05, ps, 3000, seed=11, method=method, sampling=sampling)
        c = trace_doublet(0.05, ps, 3000, seed=12, method=method, sampling=sampling)
        assert (a.e_abs_particle1, a.e_abs_particle2, a.escaped) == (b.e_abs_particle1, b.e_abs_particle2, b.escaped)
        assert a.e_abs_particle1 != c.e_abs_particle1


def test_standard_error_matches_seed_spread(ps):
    for sampling in ("random", "sobol"):
        runs = [trace_doublet(-0.1, ps, 2000, seed=s, sampling=sampling) for s in range(16)]
        spread = np.std([x.e_abs_total for x in runs], ddof=1)
        se = np.mean([x.std_error for x in runs])
        assert 0.5 < spread / se < 2.0, (sampling, spread, se)
    # stratified (Sobol) sampling is markedly less noisy than random at grazing incidence
    assert (trace_doublet(-0.1, ps, 4000, seed=1, sampling="sobol").std_error
            < 0.5 * trace_doublet(-0.1, ps, 4000, seed=1, sampling="random").std_error)


def test_angle_is_configurable(pa12):
    base = trace_doublet(0.05, pa12, 4000, seed=7)
    tilted = trace_doublet(0.05, DoubletOptics.from_material(load_material("pa12", MATERIALS), angle_deg=0.0), 4000, seed=7)
    assert base.e_abs_total != tilted.e_abs_total and tilted.ledger_error < 1e-12


@pytest.mark.parametrize("field,value", [("radius_m", -1e-4), ("radius_m", 0.0), ("refractive_index", 1.0),
                                         ("refractive_index", 0.5), ("attenuation_1_m", -1.0),
                                         ("spot_radius_m", 0.0), ("spot_radius_m", -2e-5),
                                         ("angle_deg", 90.0)])
def test_bad_optics_input_is_named(field, value):
    args = dict(radius_m=125e-6, refractive_index=1.525, attenuation_1_m=33500.0, spot_radius_m=15e-6)
    args[field] = value
    with pytest.raises(InputError) as exc:
        DoubletOptics(**args)
    assert field in str(exc.value) and repr(value) in str(exc.value)


def test_bad_rays_method_and_material(pa12):
    for rays in (0, -5, 2.5, True):
        with pytest.raises(InputError, match="n_rays"):
            trace_doublet(0.0, pa12, rays)
    with pytest.raises(InputError, match="method"):
        trace_doublet(0.0, pa12, 10, method="euler")
    with pytest.raises(InputError, match="sampling"):
        trace_doublet(0.0, pa12, 10, sampling="grid")
    with pytest.raises(InputError, match="seed"):
        trace_doublet(0.0, pa12, 10, seed=-1)
    with pytest.raises(ConfigError, match="unknown material 'pa6'"):
        load_material("pa6", MATERIALS)
    with pytest.raises(InputError, match="optics"):
        DoubletOptics.from_material({"radius_m": 1e-4})


def test_surface_event_at_the_critical_angle():
    n = 1.5997
    centres = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    theta_c = math.asin(1.0 / n)
    p = np.array([0.0, 0.0, 1.0])  # on sphere 0, outward normal +z
    k = np.array([math.sin(theta_c), 0.0, math.cos(theta_c)])
    kr, kt = np.full(3, np.nan), np.full(3, np.nan)
    refl, tir = kernels._surface_event(p, k, centres, 1.0, 0, n, True, 0.0, kr, kt)
    assert refl == pytest.approx(1.0, abs=1e-6) and np.all(np.isfinite(kr))
    assert np.linalg.norm(kr) == pytest.approx(1.0) and kr[2] < 0  # reflected back inside
    if not tir:  # a hair below θc: transmitted grazing along the surface, still finite
        assert np.all(np.isfinite(kt)) and abs(kt[2]) < 1e-4


def test_exit_through_the_neck_ridge_is_the_union_boundary():
    """Leaving the lens where both spheres overlap, the exit is the farther sphere exit."""
    centres = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    p = np.zeros(3)  # centre of the lens
    k = np.array([1.0, 0.0, 0.0])
    t_exit, sph, lo0, hi0, lo1, hi1 = kernels._union_exit(p, k, centres, 1.0, 1e-9)
    assert sph == 1 and t_exit == pytest.approx(1.5)  # sphere 0 ends at 0.5 (internal), sphere 1 at 1.5
    assert hi0 == pytest.approx(0.5)
    # absorption along it is credited half-half in the lens, then to sphere 1 alone
    acc = np.zeros(kernels.N_OUT)
    kernels._absorb_chord(1.0, 1.0, t_exit, lo0, hi0, lo1, hi1, acc)
    lens = 1 - math.exp(-0.5)
    assert acc[kernels.P1] == pytest.approx(lens / 2) and acc[kernels.P2] == pytest.approx(lens / 2 + math.exp(-0.5)
                                                                                            - math.exp(-1.5))
