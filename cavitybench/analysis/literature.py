"""Literature reference values, by (source, Ra, Pr, quantity), with citation and status.

The data live in the ``reference_data/`` folder of the repository (installed as the package
``cavitybench_reference_data``); see its README for the conventions and the status codes.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from cavitybench.base.errors import InputError

#: CSV quantity names -> metric names of cavitybench.api.metrics.
QUANTITY_TO_METRIC = {
    "Nu_0": "nu_hot_mean",
    "Nu_hot_mean": "nu_hot_mean",
    "Nu_m": "nu_hot_mean",
    "Nu_bar": "nu_bar",
    "Nu_half": "nu_half",
    "Nu_max": "nu_max",
    "Nu_min": "nu_min",
    "u_max": "u_max",
    "v_max": "v_max",
    "psi_mid": "psi_mid",
    "psi_max": "psi_max",
    "Ra_crit": "ra_crit",
    "Ra_crit_conducting": "ra_crit_conducting",
}


@dataclass(frozen=True)
class ReferenceValue:
    """One literature value.

    ``location`` maps a coordinate name (``x``, ``y``) to its value where the source gives one.
    """

    source: str
    ra: float | None
    pr: float
    quantity: str
    value: float
    location: dict
    status: str
    seen_in: str
    citation: str
    #: the value as the source printed it
    text: str = ""
    #: an absolute uncertainty stated with the value (a computed reference's convergence
    #: estimate, or the accuracy its source states: ``stated_accuracy.csv``); None: the
    #: printed digits bound it
    stated_uncertainty: float | None = None

    @property
    def uncertainty(self) -> float:
        """The stated uncertainty where it is larger, else half a unit of the last printed
        digit (what a correctly rounded value guarantees). A source's stated accuracy is its
        own claim: de Vahl Davis's four printed digits at Ra = 1e5 would claim 0.01 % where
        he states 0.3 %, and the spectral reference differs from them by up to 0.18 %."""
        rounding = 0.5 * last_digit_unit(self.text or repr(self.value))
        if self.stated_uncertainty is None:
            return rounding
        # without printed text there are no printed digits to round
        return max(self.stated_uncertainty, rounding) if self.text else self.stated_uncertainty

    @property
    def usable_as_criterion(self) -> bool:
        """UNVERIFIED values are shown but never a pass/fail criterion."""
        return self.status != "UNVERIFIED"


def last_digit_unit(text: str) -> float:
    """The value of one unit in the last printed digit of a decimal number: 0.001 for
    "1.117", 1 for "64", 10 for "2.2e2"."""
    text = text.strip().lower()
    mantissa, _, exponent = text.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def _data_file(name: str) -> Path:
    import cavitybench_reference_data  # package data, a directory (see scene.PRESETS_DIR)

    return Path(cavitybench_reference_data.__file__).parent / name


def _parse_location(text: str) -> dict:
    out = {}
    for part in filter(None, (p.strip() for p in (text or "").split(";"))):
        key, _, val = part.partition("=")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            out[key.strip()] = val.strip()
    return out


def _ra(text: str) -> float | None:
    return float(text) if text.strip() else None


@lru_cache(maxsize=1)
def citations() -> dict[str, str]:
    with _data_file("citations.csv").open(newline="") as fh:
        return {row["source"]: row["citation"] for row in csv.DictReader(fh)}


@lru_cache(maxsize=1)
def stated_accuracy() -> dict[tuple[str, float], float]:
    """{(source, Ra): relative accuracy} that sources state for their values
    (``stated_accuracy.csv``, each row with where it is stated or how it was interpolated)."""
    with _data_file("stated_accuracy.csv").open(newline="") as fh:
        return {(row["source"], float(row["ra"])): float(row["relative"])
                for row in csv.DictReader(fh)}


@lru_cache(maxsize=1)
def all_values() -> tuple[ReferenceValue, ...]:
    """Every value of ``literature_values.csv`` and of the seed's Table 1."""
    cites = citations()
    stated = stated_accuracy()
    values = []
    with _data_file("literature_values.csv").open(newline="") as fh:
        for row in csv.DictReader(fh):
            ra, value = _ra(row["ra"]), float(row["value"])
            rel = stated.get((row["source"], ra))
            values.append(ReferenceValue(
                source=row["source"], ra=ra, pr=float(row["pr"]),
                quantity=QUANTITY_TO_METRIC.get(row["quantity"], row["quantity"]),
                value=value, location=_parse_location(row["location"]),
                status=row["status"], seen_in=row["seen_in"],
                citation=cites.get(row["source"], ""), text=row["value"],
                stated_uncertainty=None if rel is None else rel * abs(value)))
    with _data_file("seed_table1.csv").open(newline="") as fh:
        for row in csv.DictReader(fh):
            values.append(ReferenceValue(
                source=row["column"], ra=_ra(row["ra"]), pr=float(row["pr"]),
                quantity=QUANTITY_TO_METRIC.get(row["quantity"], row["quantity"]),
                value=float(row["value"]), location=_parse_location(row["location"]),
                status="SEED", seen_in="seed Table 1" + (f"; {row['note']}" if row["note"] else ""),
                citation=cites.get(row["column"], ""), text=row["value"]))
    return tuple(values)


def sources() -> list[str]:
    """Source names, in the order they first appear."""
    return list(dict.fromkeys(v.source for v in all_values()))


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=1e-9)


def get(source: str, ra: float, quantity: str, pr: float = 0.71) -> ReferenceValue | None:
    """The value of ``quantity`` from ``source`` at (Ra, Pr), or None if it gives none."""
    if source not in sources():
        raise InputError("reference source", source, f"one of {sources()}")
    for v in all_values():
        if v.source == source and _same(v.ra, ra) and _same(v.pr, pr) and v.quantity == quantity:
            return v
    return None


def values_at(ra: float, pr: float = 0.71) -> list[ReferenceValue]:
    """Every value at (Ra, Pr)."""
    return [v for v in all_values() if _same(v.ra, ra) and _same(v.pr, pr)]


@lru_cache(maxsize=1)
def primary_table() -> dict[tuple[float, str], str]:
    """(Ra, metric) -> the name of the primary reference source (Pr = 0.71)."""
    with _data_file("primary.csv").open(newline="") as fh:
        return {(float(r["ra"]), r["quantity"]): r["source"] for r in csv.DictReader(fh)}


def primary(ra: float, quantity: str, pr: float = 0.71,
            override: str | None = None) -> ReferenceValue | None:
    """The primary reference value for (Ra, metric), or None where there is none.

    Parameters
    ----------
    override : str, optional
        A source to use instead of the table, where that source gives the quantity; where it
        does not, the table's choice stands.
    """
    if override is not None:
        value = get(override, ra, quantity, pr)
        if value is not None:
            return value
    if not _same(pr, 0.71):
        return None
    for (r, q), source in primary_table().items():
        if q == quantity and _same(r, ra):
            return get(source, ra, quantity, pr)
    return None


def literature_scene(scene_dict: dict) -> bool:
    """Whether the literature covers the scene: Pr = 0.71, the square, adiabatic horizontal
    walls (de Vahl Davis 1983 and its successors)."""
    return (_same(float(scene_dict.get("pr", 0.71)), 0.71)
            and _same(float(scene_dict.get("aspect", 1.0)), 1.0)
            and scene_dict.get("horizontal_walls", "adiabatic") == "adiabatic")


#: The literature's onsets of unsteadiness: walls -> (source, quantity) in reference_data
#: (Pr = 0.71, the square only).
ONSET_ANCHORS = {"adiabatic": ("LeQuereBehnia1998", "ra_crit"),
                 "conducting": ("Winters1987", "ra_crit_conducting")}


def onset_anchor(scene_dict: dict) -> ReferenceValue | None:
    """The published critical Rayleigh number of the scene's Pr, aspect ratio and walls, or
    None where the literature gives none (any aspect but 1, any Pr it does not list)."""
    source, quantity = ONSET_ANCHORS.get(scene_dict.get("horizontal_walls", "adiabatic"),
                                         (None, None))
    if source is None or float(scene_dict.get("aspect", 1.0)) != 1.0:
        return None
    return get(source, None, quantity, float(scene_dict.get("pr", 0.71)))

