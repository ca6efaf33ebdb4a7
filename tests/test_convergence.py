
import pytest

from cavitybench.convergence import three_grid


@pytest.mark.parametrize("p_true", [1.0, 2.0, 3.0])
def test_exact_power_law_on_uneven_ratios(p_true):
    """f(h) = 4 + 3 h^p on h = 0.01, 0.017, 0.03: p, f_ext recovered exactly."""
    h = (0.03, 0.01, 0.017)  # any order
    f = [4 + 3 * x**p_true for x in h]
    r = three_grid(h, f)
    assert r.behaviour == "monotone"
    assert r.order == pytest.approx(p_true, rel=1e-9)
    assert r.extrapolated == pytest.approx(4.0, abs=1e-12)
    # GCI21 = 1.25 |e21/f1| / (r^p - 1): here the error of f1 is 3 h1^p, within the GCI band
    assert abs(r.f[0] - 4) / 4 <= r.gci_fine
    assert r.in_asymptotic_range


def test_oscillatory_and_converged_are_reported():
    assert three_grid((1, 2, 4), (1.0, 1.1, 0.95)).behaviour == "oscillatory"
    assert three_grid((1, 2, 4), (2.0, 2.0, 2.0)).behaviour == "converged"
    with pytest.raises(ValueError):
        three_grid((1, 1, 2), (1.0, 2.0, 3.0))


def test_fd_nu_at_ra_1e4_is_second_order_with_gci():
    """The FD hot-wall Nu at 41/81/161 (measured in session 1): p ~ 1.94."""
    from cavitybench.runner import Case, solve_case
    from cavitybench.scene import Scene

    sols = [solve_case(Case("fd", Scene(ra=1e4), n))[0] for n in (41, 81, 161)]
    r = three_grid([1 / s.unknowns**0.5 for s in sols], [s.nu_hot_mean for s in sols])
    assert r.behaviour == "monotone" and 1.8 < r.order < 2.2
    assert abs(r.extrapolated / 2.2448 - 1) < 2e-4  # Hortmann 1990 within its digits
    assert r.gci_fine < 1e-3
