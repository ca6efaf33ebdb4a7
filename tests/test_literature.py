import pytest

from cavitybench import InputError
from cavitybench.analysis import literature


def test_loader_by_source_ra_quantity():
    v = literature.get("Hortmann1990_FV_extrapolated", 1e5, "nu_hot_mean")
    assert v.value == 4.5216 and v.status == "V2+" and "Hortmann" in v.citation
    u = literature.get("deVahlDavis1983_extrapolated", 1e3, "u_max")
    assert u.value == 3.649 and u.location == {"y": 0.813}
    assert literature.get("deVahlDavis1983_extrapolated", 1e8, "u_max") is None


def test_every_source_has_a_citation():
    cites = literature.citations()
    assert all(s in cites and cites[s] for s in literature.sources())


def test_seed_table_is_complete():
    seed = [v for v in literature.all_values() if v.source == "Danis2013_grid_ISPH_81x81"]
    # 5 quantities x 4 Ra
    assert len(seed) == 20
    assert literature.get("Danis2013_grid_ISPH_81x81", 1e6, "nu_hot_mean").value == 8.6123


@pytest.mark.parametrize("ra,quantity,source,value", [
    (1e3, "nu_hot_mean", "Wang_Hortmann_LeQuere_via_S11", 1.1178),  # five digits (V1)
    (1e4, "nu_hot_mean", "Hortmann1990_FV_extrapolated", 2.2448),
    (1e6, "nu_hot_mean", "Hortmann1990_FV_extrapolated", 8.8252),
    (1e7, "nu_hot_mean", "LeQuere1991_spectral", 16.523),
    (1e5, "u_max", "deVahlDavis1983_extrapolated", 34.73),
    (1e6, "v_max", "LeQuere1991_spectral", 220.6),
    (1e8, "nu_max", "LeQuere1991_spectral", 87.24),
])
def test_primary_table(ra, quantity, source, value):
    ref = literature.primary(ra, quantity)
    assert (ref.source, ref.value) == (source, value)


def test_override_and_unverified():
    ref = literature.primary(1e6, "u_max", override="deVahlDavis1983_extrapolated")
    assert ref.value == 64.63
    psi = literature.primary(1e6, "psi_max")
    assert psi.status == "UNVERIFIED" and not psi.usable_as_criterion
    with pytest.raises(InputError):
        literature.get("NoSuchSource", 1e3, "u_max")


def test_reference_uncertainty_is_half_a_unit_of_the_last_printed_digit():
    """Where the source states no accuracy (Hortmann 1990, Le Quere 1991)."""
    from cavitybench.analysis.literature import last_digit_unit

    assert last_digit_unit("1.117") == pytest.approx(1e-3)
    assert last_digit_unit("64") == 1.0 and last_digit_unit("2.2e2") == pytest.approx(10.0)
    assert literature.primary(1e5, "nu_hot_mean").uncertainty == pytest.approx(5e-5)  # 4.5216
    assert literature.primary(1e6, "u_max").uncertainty == pytest.approx(0.005)  # 64.83
    assert literature.primary(1e3, "nu_hot_mean").uncertainty == pytest.approx(5e-5)  # 1.1178


def test_de_vahl_davis_values_carry_the_accuracy_he_states():
    """0.1 % at Ra = 1e3 to 1 % at 1e6 (his summary), not the 0.01 % of four printed digits:
    the spectral reference differs from his values by more than their last digit."""
    u = literature.primary(1e5, "u_max")  # 34.73
    assert u.source == "deVahlDavis1983_extrapolated"
    assert u.uncertainty == pytest.approx(0.003 * 34.73)
    assert literature.primary(1e3, "nu_max").uncertainty == pytest.approx(0.001 * 1.505)
    assert literature.primary(1e6, "nu_bar").uncertainty == pytest.approx(0.01 * 8.8)
    # his values quoted elsewhere, not his bench mark, keep their printed digits
    quoted = [v for v in literature.all_values()
              if v.source == "deVahlDavis1983_as_quoted_by_Wan2001_Ref3"]
    assert quoted and all(v.stated_uncertainty is None for v in quoted)
    # a stated accuracy below the rounding does not hide the rounding
    from cavitybench.analysis.literature import ReferenceValue

    coarse = ReferenceValue("s", 1e3, 0.71, "u_max", 3.6, {}, "V1", "", "", text="3.6",
                            stated_uncertainty=1e-4)
    assert coarse.uncertainty == pytest.approx(0.05)
