"""`nearlimits simulate`: the JSON it writes and the one-line errors for bad arguments."""

import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-c", "from nearlimits.server.cli import main; main()"]


def simulate(*args):
    return subprocess.run(CLI + ["simulate", *args], capture_output=True, text=True, timeout=300)


def test_simulate_writes_the_trajectory(tmp_path):
    out = tmp_path / "run.json"
    proc = simulate(
        "--vx", "20", "--tf", "-1500", "--tr", "-1500", "--steer", "3", "--duration", "0.5", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    for key in ("t", "X", "Y", "psi", "vx", "vy", "yaw_rate", "roll", "pitch"):
        assert len(data[key]) == 501
    assert set(data["omega"]) == {"FL", "FR", "RL", "RR"}
    assert data["t"][-1] == pytest.approx(0.5)
    # Braking: the speed falls by roughly 7-10 m/s^2 x 0.5 s; steering left turns the car left.
    assert 14.5 < data["vx"][-1] < 16.8
    assert data["psi"][-1] > 0.0


@pytest.mark.parametrize(
    "args,message",
    [
        (["--vx", "0", "--tf", "0", "--duration", "1"], "vx: must be in [0.5, 100] m/s"),
        (["--vx", "10", "--tf", "2000", "--duration", "1"], "tf: must be in [-1500, 1250] N m"),
        (["--vx", "10", "--tf", "0", "--steer", "45", "--duration", "1"], "steer: must be in [-30, 30] deg"),
        (["--vx", "10", "--tf", "0", "--mu", "3", "--duration", "1"], "mu: must be in [0.05, 1.5]"),
        (["--vx", "10", "--tf", "0", "--duration", "1", "--vehicle", "missing.json"], "does not exist"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, args, message):
    proc = simulate(*args, "--out", str(tmp_path / "x.json"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "x.json").exists()
