"""Whether a converged steady state is what the flow does: stable, physically unstable, or
unknown, never "stable" without evidence.

A steady solver converges to the steady branch past the onset of unsteadiness too (the
discrete problem has that solution); whether the flow would stay there is a separate
question, answered by evidence of two kinds:

- the run's own eigenvalues (scenes with outputs ``eigenvalues``,
  :mod:`cavitybench.numerics.eigen`): a leading eigenvalue with a positive real part makes
  the state physically unstable; all found with negative real parts make it stable;
- a known onset of unsteadiness for the scene's Pr, aspect ratio and walls (a stored onset
  study, else the literature's, :func:`cavitybench.analysis.literature.onset_anchor`): past
  it the state is physically unstable, below it stable.

Without either the verdict is ``unknown``. A growth rate within :data:`GROWTH_TOL` of the
eigenvalue's modulus from zero decides nothing: it is below what the search resolves.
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
    growth, pair = _growth(row)
    if growth is not None and growth > 0:
        return UNSTABLE, f"its leading eigenvalue grows: {pair}"
    if onset is not None and float(row["ra"]) > onset[0]:
        return UNSTABLE, f"past the onset of unsteadiness, Ra_c = {onset[0]:.6g} ({onset[1]})"
    if growth is not None and growth < 0:
        return STABLE, f"every eigenvalue found decays: the leading one is {pair}"
    if onset is not None:
        return STABLE, f"below the onset of unsteadiness, Ra_c = {onset[0]:.6g} ({onset[1]})"
    return UNKNOWN, ("no eigenvalues computed and no known onset for this Pr, aspect ratio "
                     "and walls")


def _growth(row: dict) -> tuple[int | None, str]:
    """(+1 growing, -1 decaying, 0 undecided; None without eigenvalues) of the row's leading
    eigenvalue, and the eigenvalue as text."""
    lead = ((row.get("run_extra") or {}).get("eigenvalues") or {}).get("leading")
    if lead is None:
        return None, ""
    re, im = float(lead[0]), abs(float(lead[1]))
    tol = GROWTH_TOL * max(abs(complex(re, im)), 1.0)
    pair = f"{re:+.4g} ± {im:.4g}i" if im else f"{re:+.4g}"
    return (1 if re > tol else -1 if re < -tol else 0), pair

