"""The planners' speed-bound source (``viability``) reaches the closed loop from every edge: the
API's drive and compare jobs, the CLI, the service; a bad value is refused naming the field."""

from __future__ import annotations

import subprocess
import sys

import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.services.drives import DriveInputs, drive
from nearlimits.services.jobs import WorkContext
from nearlimits.storage.tracks import TrackStore


class _Captured(Exception):
    pass


def test_the_service_hands_the_source_and_mu_to_the_planner():
    seen = {}

    def fake_loop(track, planner_options=None, **_):
        seen.update(planner_options)
        raise _Captured()

    inputs = DriveInputs(track=TrackStore(None).load("spielberg"), viability="raceline", mu=0.7)
    with pytest.raises(_Captured):
        drive(inputs, WorkContext(), closed_loop=fake_loop)
    assert seen == {"mu": 0.7, "viability": "raceline"}


@pytest.mark.parametrize("route", ["/api/jobs/drive", "/api/jobs/compare"])
def test_the_api_refuses_an_unknown_source_naming_it(tmp_path, route):
    with TestClient(make_app(tmp_path)) as client:
        r = client.post(route, json={"track": "spielberg", "viability": "apex"})
        assert r.status_code == 422, r.text
        assert "centreline" in field_errors(r)["viability"]


def test_the_cli_refuses_an_unknown_source_in_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "nearlimits.server.cli", "drive", "--planner", "2di", "--viability",
                        "apex", "--out", "x.json"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "viability" in lines[0] and "raceline" in lines[0]
