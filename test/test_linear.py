"""Linear analysis: eqs (19), (23), (26)-(27), LQR (issue 2, test 3)."""
import control
import numpy as np
import pytest

from emva_ros.core import linear
from emva_ros.core.magnet import make_magnet
from emva_ros.core.plant import make_rhs

OPERATING_POINTS = [(-1.0e-3, 5.0), (0.5e-3, 15.0), (2.0e-3, 30.0)]  # (x_a [m], i [A])


def numeric_linearization(p, xa, current, h=1e-9):
    """A, B of the nonlinear plant about (x_a, x_v static, v = 0) with the lower coil's
    current held (flux follows the gap), by central differences of the plant's own rhs."""
    rhs, mag = make_rhs(p), make_magnet(p.magnet)
    half = 0.5 * p.stroke
    r = p.mechanics.k_m / (p.mechanics.k_m + p.mechanics.k_l)
    x0 = np.array([xa, r * xa, 0.0, 0.0])

    def f(x, i):
        lam = mag.flux(i, half - x[0])
        d = rhs([x[0], x[1], x[2], x[3], 0.0, lam, 0, 0, 0, 0], 0.0, 0.0, 0.0)
        return np.array(d[:4])

    a = np.column_stack([(f(x0 + h * e, current) - f(x0 - h * e, current)) / (2 * h)
                         for e in np.eye(4)])
    b = ((f(x0, current + 1e-6) - f(x0, current - 1e-6)) / 2e-6).reshape(4, 1)
    return a, b


@pytest.mark.parametrize('xa,current', OPERATING_POINTS)
def test_transfer_functions_match_numeric_linearization(paper, xa, current):
    p = paper.replace(magnet={'model': 'inverse_square', 'leakage_inductance': 0.0})
    gap = 0.5 * p.stroke - xa
    g1, g2 = linear.small_signal_gains(p.magnet.k_ka, p.magnet.k_kb, current, gap)
    tf_a, tf_v = linear.current_transfer_functions(p, g1, g2)
    a, b = numeric_linearization(p, xa, current)
    sys = control.ss(a, b, np.eye(4)[:2], np.zeros((2, 1)))
    for w in np.logspace(1, 4.5, 12):
        num = sys(1j * w)
        assert tf_a(1j * w) == pytest.approx(num[0, 0], rel=1e-4)
        assert tf_v(1j * w) == pytest.approx(num[1, 0], rel=1e-4)


def test_gains_of_eq19_match_finite_differences(paper):
    mag = make_magnet(paper.replace(magnet={'model': 'inverse_square'}).magnet)
    for gap, i in ((1e-3, 10.0), (3e-3, 30.0)):
        assert linear.small_signal_gains(paper.magnet.k_ka, paper.magnet.k_kb, i, gap) == \
            pytest.approx(linear.numeric_gains(mag, i, gap), rel=1e-6)


def test_printed_signs_are_unstable_physical_are_stable(paper):
    assert np.max(linear.modes(paper, 'printed').real) > 100.0
    assert np.max(linear.modes(paper, 'physical').real) < 0.0


def test_lqr_gain_solves_the_riccati_equation(paper):
    k, e = linear.lqr_gain(paper, output='state')
    cl = linear.closed_loop_eigenvalues(paper, k)
    assert np.allclose(np.sort_complex(cl), np.sort_complex(e))
    assert np.max(cl.real) < 0
