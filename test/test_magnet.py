"""Static magnet curves, Figs 9-11 (issue 2, test 5)."""
import numpy as np
import pytest

from emva_ros.core.magnet import bh_curve, make_magnet

CURRENTS = [1.0, 5.0, 10.0, 20.0, 40.0]
GAPS = [0.0, 0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3]


@pytest.fixture(params=['inverse_square', 'saturating'])
def magnet(request, paper):
    return make_magnet(paper.replace(magnet={'model': request.param}).magnet)


def test_force_and_flux_grow_with_current_and_fall_with_gap(magnet):
    force = np.array([[magnet.force(i, g) for g in GAPS] for i in CURRENTS])
    flux = np.array([[magnet.flux(i, g) for g in GAPS] for i in CURRENTS])
    for table in (force, flux):
        assert (np.diff(table, axis=0) > 0).all(), 'must grow with current'
        assert (np.diff(table, axis=1) < 0).all(), 'must fall with gap'


def test_current_and_flux_are_inverse(magnet):
    for i in CURRENTS:
        for g in GAPS:
            assert magnet.current(magnet.flux(i, g), g) == pytest.approx(i, rel=1e-9)


def test_hot_path_agrees_with_current_and_force(magnet):
    """current_and_force (the plant's hot path, from flux) is force(current(flux))."""
    for i in CURRENTS:
        for g in GAPS:
            lam = magnet.flux(i, g)
            cur, force = magnet.current_and_force(lam, g)
            assert cur == pytest.approx(i, rel=1e-9)
            assert force == pytest.approx(magnet.force(i, g), rel=1e-9)


def test_force_inversion(magnet):
    for i in CURRENTS:
        for g in GAPS:
            f = magnet.force(i, g)
            assert magnet.current_for_force(f, g) == pytest.approx(i, rel=1e-6)


def test_saturating_model_approaches_inverse_square_at_low_current(paper):
    sat = make_magnet(paper.replace(magnet={'model': 'saturating'}).magnet)
    lin = make_magnet(paper.replace(magnet={'model': 'inverse_square'}).magnet)
    for g in GAPS:
        assert sat.force(0.05, g) == pytest.approx(lin.force(0.05, g), rel=1e-2)
        assert sat.flux(0.05, g) == pytest.approx(lin.flux(0.05, g), rel=1e-2)
    # and saturates at high current: less force than the unsaturated law
    assert sat.force(40.0, 0.0) < 0.5 * lin.force(40.0, 0.0)


def test_co_energy_derivative_is_the_force(magnet):
    """eq (11): F = dW'/dx at constant current (x toward the pole: -d/dgap)."""
    for i in (5.0, 20.0):
        for g in (0.5e-3, 2e-3):
            h = 1e-8
            dw = -(magnet.co_energy(i, g + h) - magnet.co_energy(i, g - h)) / (2 * h)
            assert dw == pytest.approx(magnet.force(i, g), rel=1e-5)


def test_bh_curve_saturates(paper):
    h = np.array([0.0, 100.0, 1e3, 1e4, 1e5])
    b = np.array([bh_curve(x, paper.magnet) for x in h])
    assert b[0] == 0.0 and (np.diff(b) > 0).all()
    slope = np.diff(b) / np.diff(h)
    assert (np.diff(slope) < 0).all()  # dB/dH falls: saturation (eq 2)
    assert 1.5 < bh_curve(1e4, paper.magnet) < 2.2  # a soft steel's knee, in tesla
