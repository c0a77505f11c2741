"""`nearlimits envelope` / `fit`: files written, one-line errors. In-process, 64 samples: ~30 s."""

import json
import sys

import numpy as np
import pytest

from nearlimits.server import cli
from nearlimits.storage import load_approximation


def _run(monkeypatch, *args):
    monkeypatch.setattr(sys, "argv", ["nearlimits", *args])
    try:
        cli.main()
    except SystemExit as exc:
        return exc.code or 0
    return 0


def test_envelope_writes_accel_and_controls(tmp_path, monkeypatch):
    out = tmp_path / "e.npz"
    assert _run(monkeypatch, "envelope", "--vx", "20", "--samples", "64", "--seed", "3", "--out", str(out)) == 0
    data = np.load(out)
    assert data["accel"].shape == (64, 3) and data["controls"].shape == (64, 3)
    assert np.all(np.isfinite(data["accel"])) and float(data["vx_mps"]) == 20.0


@pytest.mark.parametrize(
    "args, field",
    [
        (["--vx", "20", "--mu", "3"], "mu"),
        (["--vx", "0.1"], "vx"),
        (["--vx", "20", "--samples", "0"], "samples"),
        (["--vx", "10", "--vy", "12"], "vy"),
        (["--vx", "20", "--horizon", "5"], "horizon"),
    ],
)
def test_envelope_bad_arguments_exit_2_with_one_line(tmp_path, monkeypatch, capsys, args, field):
    assert (
        _run(
            monkeypatch,
            "envelope",
            *args,
            "--samples" if "--samples" not in args else "--seed",
            "16" if "--samples" not in args else "0",
            "--out",
            str(tmp_path / "x.npz"),
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not (tmp_path / "x.npz").exists()


def test_fit_writes_the_papers_fields_and_quality(tmp_path, monkeypatch):
    out, ggv = tmp_path / "fit.json", tmp_path / "ggv.csv"
    code = _run(
        monkeypatch,
        "fit",
        "--samples",
        "64",
        "--workers",
        "1",
        "--vx-sweep",
        "20,30,40",
        "--vy-sweep",
        "-4,0,4",
        "--out",
        str(out),
        "--ggv",
        str(ggv),
    )
    assert code == 0
    data = json.loads(out.read_text())
    for key in ("alpha", "beta", "A", "b", "ax_min", "ax_max", "v_range_mps", "quality", "paper_quality", "fit"):
        assert key in data
    assert len(data["ax_min"]) == 3 and len(data["ax_max"]) == 2 and len(data["A"]) == 6
    approx = load_approximation(out)
    assert approx.alpha_mps2 == data["alpha"]
    assert ggv.read_text().startswith("# v_mps, ax_max_mps2, ay_max_mps2\n")
    assert _run(monkeypatch, "fit", "--samples", "64", "--workers", "0", "--out", str(out)) == 2
