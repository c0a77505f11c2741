"""`nearlimits envelope` / `fit`: files written, one-line errors, --tire. In-process, 64-256 samples: ~40 s."""

import json
import sys

import numpy as np
import pytest

from nearlimits.server import cli
from nearlimits.storage import data_path, load_approximation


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
        (["--vx", "-3", "--samples", "20000"], "vx"),  # a count that shows the progress bar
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
    assert len(err) == 1 and err[0].startswith(f"nearlimits: error: {field}")  # no progress bar before it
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


def test_tire_option_replaces_the_cars_tires(tmp_path, monkeypatch):
    """--tire FILE.tir through the real command line: CommonRoad's tire (mu_y 1.05 at every load,
    against the book tire's 0.96 at the berline's front load) widens the lateral envelope for the
    same controls (docs/vehicles.md: +17 % at 10^4 samples), and the file records the car's name."""
    ay = {}
    for label, extra in (("book", []), ("adams", ["--tire", str(data_path("tires", "commonroad-adams.tir"))])):
        out = tmp_path / f"{label}.npz"
        # 2000 samples: the viewer's chunk, whose compiled shape the other envelope tests share
        args = ["envelope", "--vx", "20", "--samples", "2000", "--seed", "0", "--out", str(out), *extra]
        assert _run(monkeypatch, *args) == 0
        data = np.load(out)
        ay[label] = float(np.abs(data["accel"][:, 1]).max())
        assert str(data["vehicle"]) == ("berline" if label == "book" else "berline + commonroad-adams")
    assert ay["adams"] > 1.08 * ay["book"]


def test_a_missing_tire_file_exits_2_naming_it(tmp_path, monkeypatch, capsys):
    missing = tmp_path / "none.tir"
    assert _run(monkeypatch, "envelope", "--vx", "20", "--tire", str(missing), "--out", str(tmp_path / "x.npz")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.tir" in err[0] and "does not exist" in err[0]
