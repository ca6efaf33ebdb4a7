"""The transient study: histories, snapshots, the time-step check."""

import numpy as np
import pytest

from cavitybench.cli import main
from cavitybench.harness.store import ResultStore


def test_transient_study(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["transient", "--ra", "1e4", "--solvers", "fd,grid-isph", "--resolution", "13",
          "--t-end", "0.03", "--snapshots", "0.01,0.03", "--history-interval", "0.002"])
    md = (tmp_path / "results" / "reports" / "transient-ra1e4.md").read_text()
    assert "Nu\\_m(t) on both walls" in md and "t = 0.01: streamlines and isotherms" in md
    assert md.count("| converged |") == 2
    # the time-step check ran: a refined-dt row exists for both solvers
    df = ResultStore(tmp_path / "results").load()
    assert len(df) == 2 * 3  # main, refined dt, one snapshot (t = 0.03 is the main run)


def test_time_to_steady():
    from cavitybench.studies.transient import time_to_steady

    t = np.linspace(0, 1, 1001)
    nu = 2 + np.exp(-t / 0.05)
    ts = time_to_steady(t, nu)
    assert ts == pytest.approx(0.05 * np.log(0.5 / 0.01 * 1), abs=0.01)  # |e^{-t/tau}| < 1 % of 2
    assert time_to_steady(t, 2 + t) is None  # still drifting


def test_characteristic_times_of_an_overshooting_history():
    from cavitybench.studies.transient import characteristic_times

    t = np.linspace(0, 1, 2001)
    nu = 2 - np.exp(-t / 0.1) * np.cos(2 * np.pi * t / 0.4)  # peak, then a minimum, decaying
    marks = characteristic_times(t, nu)
    k = np.argmax(nu[: 1000])
    assert marks["peak"] == pytest.approx(t[k], abs=1e-3)
    assert marks["before peak"] == pytest.approx(t[k] / 2, abs=1e-3)
    assert marks["peak"] < marks["minimum after peak"] < marks["end"] == 1.0
    mono = characteristic_times(t, 2 - np.exp(-t / 0.1))
    assert "peak" not in mono and set(mono) == {"before peak", "end"}


def test_transient_auto_snapshots(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["transient", "--ra", "1e4", "--solvers", "fd", "--resolution", "13",
          "--t-end", "0.1", "--history-interval", "0.002"])
    md = (tmp_path / "results" / "reports" / "transient-ra1e4.md").read_text()
    for label in ("before peak", "peak", "end"):
        assert f"## {label}: streamlines and isotherms" in md
