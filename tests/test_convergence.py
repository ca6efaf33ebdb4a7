
import pytest

from cavitybench.analysis.convergence import asymptotic_check, three_grid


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


def test_divergent_sequence_gets_no_order():
    """Differences that grow under refinement fit no positive order: divergent, not p > 0
    (Celik's formula with |.| would report an order for them)."""
    r = three_grid((0.1, 0.05, 0.025), (1.0, 1.1, 1.4))  # e32 = 0.1, e21 = 0.3 (fine to coarse)
    assert r.behaviour == "divergent" and r.order is None and r.extrapolated is None
    h = [0.1 / 2**k for k in range(4)]
    assert not asymptotic_check(h, [1 + 0.01 * 2**k for k in range(4)], 2.0).in_range


def test_monotone_outside_the_asymptotic_range_fails_the_check():
    """f = 1 + h^2 + 40 h^4 on coarse grids converges monotonically with an observed order
    near 3.3: a second-order method outside its asymptotic range."""
    h = [0.2, 0.1, 0.05]
    f = [1 + x**2 + 40 * x**4 for x in h]
    check = asymptotic_check(h, f, 2.0)
    assert check.triples[-1].behaviour == "monotone" and check.triples[-1].order > 2.6
    assert not check.in_range and "against formal 2" in check.verdict


def test_monotone_inside_the_asymptotic_range_passes_the_check():
    h = [0.04, 0.02, 0.01, 0.005]
    f = [1 + x**2 + x**3 for x in h]
    check = asymptotic_check(h, f, 2.0)
    assert check.in_range, check.verdict


def test_formal_order_with_a_rising_error_constant_fails_the_four_grid_check():
    """Each triple's order is within 30 % of the formal 2 (2.5 on the coarse triple, 1.8 on
    the fine one), but they disagree by 28 %: the error constant still moves."""
    f1, e21 = 1.0, 1e-4
    e32 = e21 * 2**1.8
    e43 = e32 * 2**2.5
    f = [f1 + e21 + e32 + e43, f1 + e21 + e32, f1 + e21, f1]  # coarse to fine
    h = [0.08, 0.04, 0.02, 0.01]
    check = asymptotic_check(h, f, 2.0)
    assert [round(t.order, 6) for t in check.triples] == [2.5, 1.8]
    assert not check.in_range and "disagree" in check.verdict
    assert asymptotic_check(h[1:], f[1:], 2.0).in_range  # three grids alone cannot see it


def test_oscillatory_and_converged_are_reported():
    assert three_grid((1, 2, 4), (1.0, 1.1, 0.95)).behaviour == "oscillatory"
    assert three_grid((1, 2, 4), (2.0, 2.0, 2.0)).behaviour == "converged"
    with pytest.raises(ValueError):
        three_grid((1, 1, 2), (1.0, 2.0, 3.0))


def test_fd_nu_at_ra_1e4_is_second_order_with_gci():
    """The FD hot-wall Nu at 41/81/161 (measured in session 1): p ~ 1.94."""
    from cavitybench.api.scene import Scene
    from cavitybench.harness.runner import Case, solve_case

    sols = [solve_case(Case("fd", Scene(ra=1e4), n))[0] for n in (41, 81, 161)]
    r = three_grid([1 / s.unknowns**0.5 for s in sols], [s.nu_hot_mean for s in sols])
    assert r.behaviour == "monotone" and 1.8 < r.order < 2.2
    assert abs(r.extrapolated / 2.2448 - 1) < 2e-4  # Hortmann 1990 within its digits
    assert r.gci_fine < 1e-3


def test_exponential_convergence_is_in_range_and_an_algebraic_check_would_reject_it():
    """Spectral values whose differences shrink by 100 each refinement: in range as
    exponential convergence; the algebraic check with the old formal order 8 called the
    observed order (tens) out of range."""
    h = [1 / 24, 1 / 40, 1 / 56, 1 / 72]
    f = [4.0 + 1e-3 * 0.01**k for k in range(4)]
    check = asymptotic_check(h, f, 8.0, "exponential")
    assert check.in_range and check.verdict.startswith("exponential")
    assert not asymptotic_check(h, f, 8.0).in_range


def test_exponential_convergence_at_round_off_and_a_stalled_sequence():
    h = [1 / 24, 1 / 40, 1 / 56]
    assert asymptotic_check(h, [4.0, 4.0 + 1e-13, 4.0 - 1e-13], 8.0, "exponential").in_range
    stalled = asymptotic_check(h, [4.0, 4.001, 4.0018], 8.0, "exponential")
    assert not stalled.in_range and "not shrinking" in stalled.verdict


def test_a_runaway_order_iteration_is_held_at_p_max():
    """fd at Ra = 1e3, u_max_y on 13, 11 and 7 nodes (a compare after a stability map, in one
    store): on these unequal ratios the fixed-point iteration for p runs away, and r**p once
    overflowed and crashed the report. It is held at p_max, as the result always was."""
    h = [1 / 13, 1 / 11, 1 / 7]
    f = [0.8069476001384897, 0.8016958771266617, 0.7869023870357882]
    res = three_grid(h, f)
    assert res.behaviour == "monotone" and res.order == 20.0
    assert abs(res.extrapolated - f[0]) < abs(f[1] - f[0])


def test_round_off_differences_give_no_order():
    """grid-isph's Nu_bar in pure conduction on 11, 13, 21 nodes: the three values differ in
    the last bit, and the iteration for p went to 0, where it once divided by zero."""
    h = [1 / 11, 1 / 13, 1 / 21]
    f = [1.0007954430582309, 1.000795443058231, 1.0007954430582313]
    res = three_grid(h, f)
    assert res.behaviour == "undefined" and res.order is None
