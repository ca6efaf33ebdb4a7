"""Whether a converged steady state is what the flow does: stable, physically unstable, or
unknown, never "stable" without evidence.

A steady solver converges to the steady branch past the onset of unsteadiness too (the
discrete problem has that solution); whether the flow would stay there is a separate
question, answered by evidence of two kinds:

- the run's own eigenvalues (scenes with outputs ``eigenvalues``,
  :mod:`cavitybench.numerics.eigen`): one growth rate positive beyond its uncertainty makes
  the state physically unstable, all negative beyond theirs make it stable. Each uncertainty
  is the discretisation error against the companion run
  (:func:`cavitybench.analysis.estimate.growth_rates`). A coarse grid can move a decaying
  pair across zero: FEM at 24^2 finds Re lambda = +1.1 at Pr = 0.01, Ra = 1e5, where 32^2
  and 48^2 find -1.2 and -3.4.
- a known onset of unsteadiness for the scene's Pr, aspect ratio and walls (a stored onset
  study, else the literature's, :func:`cavitybench.analysis.literature.onset_anchor`): past
  it the state is physically unstable, below it stable.

Without either the verdict is ``unknown``. A growth rate within its uncertainty of zero
decides nothing, nor does one without an uncertainty (estimate off), nor one within
:data:`GROWTH_TOL` of the eigenvalue's modulus from zero: that is below what the search
resolves.
"""

from __future__ import annotations

from cavitybench.api.solver import Status

STABLE, UNSTABLE, UNKNOWN = "stable", "physically unstable", "unknown"

#: |Re lambda| / max(|lambda|, 1) below which the sign of a growth rate is not trusted.
GROWTH_TOL = 1e-6


def physical_verdict(row: dict, onset: tuple | None) -> tuple[str, str] | None:
    """(verdict, evidence) of a converged steady run; None for any other run. ``onset``:
    (Ra_c, source) of the scene's onset of unsteadiness, or None where none is known."""
    if row["status"] != Status.CONVERGED or row.get("mode", "steady") != "steady":
        return None
    growth, evidence = _growth(row)
    if growth is not None and growth > 0:
        return UNSTABLE, evidence
    if onset is not None and float(row["ra"]) > onset[0]:
        return UNSTABLE, f"past the onset of unsteadiness, Ra_c = {onset[0]:.6g} ({onset[1]})"
    if growth is not None and growth < 0:
        return STABLE, evidence
    if onset is not None:
        return STABLE, f"below the onset of unsteadiness, Ra_c = {onset[0]:.6g} ({onset[1]})"
    if growth == 0:
        return UNKNOWN, f"{evidence}, and no onset is known for this Pr, aspect ratio and walls"
    return UNKNOWN, ("no eigenvalues computed and no known onset for this Pr, aspect ratio "
                     "and walls")


def _growth(row: dict) -> tuple[int | None, str]:
    """(+1 one grows, -1 all decay, 0 undecided; None without eigenvalues) of the row's
    eigenvalues beyond their uncertainties, and the evidence as text."""
    lead = ((row.get("run_extra") or {}).get("eigenvalues") or {}).get("leading")
    if lead is None:
        return None, ""
    rates = (row.get("discretisation") or {}).get("growth_rates")
    if not rates:
        return 0, (f"its leading eigenvalue {_text(lead)} has no uncertainty (no companion "
                   "run)")
    for e in rates:
        if e["eigenvalue"][0] > _tolerance(e):
            return 1, f"an eigenvalue grows: {_text(e['eigenvalue'], e)}"
    open_ = [e for e in rates if e["eigenvalue"][0] >= -_tolerance(e)]
    if open_:
        e = open_[0]
        return 0, f"an eigenvalue is within its uncertainty of zero: {_text(e['eigenvalue'], e)}"
    return -1, (f"all {len(rates)} eigenvalues found decay beyond their uncertainty; the "
                f"leading one is {_text(rates[0]['eigenvalue'], rates[0])}")


def _tolerance(e: dict) -> float:
    """A growth rate's uncertainty, at least the search's round-off."""
    re, im = e["eigenvalue"]
    return max(float(e["u"]), GROWTH_TOL * max(abs(complex(re, im)), 1.0))


def _text(z, e: dict | None = None) -> str:
    re, im = float(z[0]), abs(float(z[1]))
    out = f"{re:+.4g} ± {im:.4g}i" if im > 1e-9 * max(abs(re), 1.0) else f"{re:+.4g}"
    if e is not None:
        out += (f" (Re lambda ± {e['u']:.2g}, against the companion run's "
                f"{e['companion'][0]:+.4g})")
    return out
