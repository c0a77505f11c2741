"""Exports of the convex approximation: every form (numpy, CasADi, compiled C, JSON) is the same
constraint h <= 0 as ``ConvexApproximation.contains``; TUM CSVs; the CasADi example; the CLI."""

import ctypes
import json
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import typer

from nearlimits.core import NearLimitsError, ParameterError, berline, paper_approximation
from nearlimits.core.approximation_export import (
    approximation_from_constraint_json,
    constraint_function,
    constraint_json,
    constraint_values,
    row_names,
)
from nearlimits.core.tracking_calibration import straight_line_drive
from nearlimits.storage import data_path, load_approximation
from nearlimits.storage.exports import (
    constraint_schema,
    export,
    write_ax_max_machines,
    write_c,
    write_casadi,
    write_constraint_json,
    write_ggv,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def approx():
    return load_approximation(data_path("berline-approximation.json"))


def _points(n, seed=0):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(5.0, 40.0, n),
        rng.uniform(-12.0, 6.0, n),
        rng.uniform(-12.0, 12.0, n),
        rng.uniform(-15.0, 15.0, n),
    )


def test_rows_are_the_approximation_feasible_exactly_when_contains_says_so(approx):
    v, ax, ay, ap = _points(20_000)
    h = constraint_values(approx, v, ax, ay, ap)
    assert h.shape == (20_000, 3 + len(approx.b)) and len(row_names(approx)) == h.shape[1]
    inside = approx.contains(np.stack([ax, ay, ap], axis=1), v)
    assert np.array_equal(np.all(h <= 0.0, axis=1), inside)
    assert 0.05 < inside.mean() < 0.95  # the points straddle the boundary
    # On the ellipse's a_Y axis the ellipse row is exactly 0; at rest every row is strictly negative.
    assert constraint_values(approx, 20.0, 0.0, approx.beta_mps2, 0.0)[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(constraint_values(approx, 20.0, 0.0, 0.0, 0.0) < 0.0)
    # Braking harder than a_X^min(v) violates exactly the ax_min row.
    h_brake = constraint_values(approx, 30.0, approx.ax_min(30.0) - 0.1, 0.0, 0.0)
    assert h_brake[1] == pytest.approx(0.1) and h_brake[2] < 0.0


def test_casadi_function_and_its_saved_file_match_numpy(approx, tmp_path):
    v, ax, ay, ap = _points(500, seed=1)
    expected = constraint_values(approx, v, ax, ay, ap)
    f = constraint_function(approx)
    assert f.name_in() == ["v_x", "a_x", "a_y", "a_psi"] and f.name_out() == ["h"]
    loaded = ca.Function.load(str(write_casadi(approx, tmp_path / "h.casadi")))
    for fun in (f, loaded):
        got = np.asarray(fun.map(len(v))(v, ax, ay, ap)).T
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    # Differentiable: d h_ellipse / d a_y = 2 a_y / beta^2.
    jac = ca.Function("j", [s := ca.SX.sym("s", 4)], [ca.jacobian(f(s[0], s[1], s[2], s[3]), s)])
    assert float(jac([20.0, 1.0, 3.0, 0.0])[0, 2]) == pytest.approx(2 * 3.0 / approx.beta_mps2**2)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_generated_c_compiled_agrees_with_python_to_1e9_on_10k_points(approx, tmp_path):
    c_file, h_file = write_c(approx, tmp_path / "berline_h.c")
    assert h_file.name == "berline_h.h" and "BERLINE_H_N_ROWS 9" in h_file.read_text()
    driver = tmp_path / "driver.c"  # includes the header: a declaration that does not match fails to compile
    driver.write_text(
        '#include "berline_h.h"\nint rows(void) { return BERLINE_H_N_ROWS; }\n'
        "int call(double *h) { return berline_h_eval(20.0, 0.0, 0.0, 0.0, h); }\n"
    )
    lib = tmp_path / "libberline_h.so"
    subprocess.run(
        [
            "cc",
            "-O2",
            "-shared",
            "-fPIC",
            "-Wall",
            "-Werror=implicit-function-declaration",
            "-o",
            str(lib),
            str(c_file),
            str(driver),
            "-lm",
        ],
        check=True,
        capture_output=True,
    )
    so = ctypes.CDLL(str(lib))
    so.berline_h_eval.argtypes = [ctypes.c_double] * 4 + [ctypes.POINTER(ctypes.c_double)]
    so.berline_h_eval.restype = ctypes.c_int
    assert so.rows() == 9
    n = 10_000
    v, ax, ay, ap = _points(n, seed=2)
    expected = constraint_values(approx, v, ax, ay, ap)
    out = np.empty(9)
    ptr = out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    worst = 0.0
    for i in range(n):
        assert so.berline_h_eval(v[i], ax[i], ay[i], ap[i], ptr) == 0
        worst = max(worst, float(np.max(np.abs(out - expected[i]))))
    assert worst <= 1e-9


def _validate(instance, schema, path="$"):
    """The JSON Schema keywords the shipped schema uses (no dependency on jsonschema)."""
    if "const" in schema and instance != schema["const"]:
        raise ValueError(f"{path}: must be {schema['const']!r}")
    if "enum" in schema and instance not in schema["enum"]:
        raise ValueError(f"{path}: must be one of {schema['enum']}")
    kind = schema.get("type")
    types = {"object": dict, "array": list, "string": str, "number": (int, float)}
    if kind and (not isinstance(instance, types[kind]) or isinstance(instance, bool)):
        raise ValueError(f"{path}: must be a {kind}")
    if kind == "number":
        if "exclusiveMinimum" in schema and not instance > schema["exclusiveMinimum"]:
            raise ValueError(f"{path}: must be > {schema['exclusiveMinimum']}")
        if not schema.get("minimum", -np.inf) <= instance <= schema.get("maximum", np.inf):
            raise ValueError(f"{path}: out of range")
    if kind == "array":
        if not schema.get("minItems", 0) <= len(instance) <= schema.get("maxItems", 10**9):
            raise ValueError(f"{path}: wrong number of items")
        for i, item in enumerate(instance):
            _validate(item, schema.get("items", {}), f"{path}[{i}]")
    if kind == "object":
        for key in schema.get("required", []):
            if key not in instance:
                raise ValueError(f"{path}: missing {key}")
        props = schema.get("properties", {})
        for key, value in instance.items():
            if key not in props:
                if schema.get("additionalProperties", True) is False:
                    raise ValueError(f"{path}: unexpected {key}")
                continue
            _validate(value, props[key], f"{path}.{key}")


def test_constraint_json_is_valid_against_the_shipped_schema_and_reads_back(approx, tmp_path):
    schema = constraint_schema()
    data = json.loads(write_constraint_json(approx, tmp_path / "h.json").read_text())
    _validate(data, schema)
    assert data["$schema"] == schema["$id"]
    back = approximation_from_constraint_json(data)
    assert back == approx
    v, ax, ay, ap = _points(200, seed=3)
    assert np.array_equal(constraint_values(back, v, ax, ay, ap), constraint_values(approx, v, ax, ay, ap))
    for broken, words in [
        ({**data, "ellipse": {"alpha_mps2": -1.0, "beta_mps2": 9.0}}, "alpha_mps2"),
        ({**data, "polytope": {**data["polytope"], "b": [-1.0] * 6}}, "b[0]"),
        ({k: v for k, v in data.items() if k != "ax_bounds"}, "missing ax_bounds"),
        ({**data, "version": 2}, "version"),
    ]:
        with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
            _validate(broken, schema)


def test_tum_csv_files(approx, tmp_path):
    ggv = write_ggv(approx, tmp_path / "ggv.csv").read_text().splitlines()
    assert ggv[0] == "# v_mps, ax_max_mps2, ay_max_mps2"
    machines = write_ax_max_machines(approx, tmp_path / "ax_max_machines.csv").read_text().splitlines()
    assert machines[0] == "# v_mps, ax_max_machines_mps2"
    table = {float(a): float(b) for a, b in (line.split(",") for line in machines[1:])}
    assert table[20.0] == pytest.approx(float(approx.ax_max(20.0)), abs=1e-4)
    # The drive limit falls with speed (drag), and stays below the braking magnitude.
    assert table[35.0] < table[10.0] < -float(approx.ax_min(10.0))
    assert max(table) == 90.0 and table[90.0] == pytest.approx(float(approx.ax_max(approx.v_range_mps[1])), abs=1e-4)


def test_tum_machines_with_a_vehicle_is_its_drive_without_drag(approx, tmp_path):
    """TUM subtracts the drag itself (dragcoeff v^2 / m_veh): with a vehicle the machines table is
    the car's drive without it, and the mass and dragcoeff it names give back nearlimits' full
    drive a_0 - k v^2 at every speed; any other format refuses the vehicle."""
    car = berline()
    lines = write_ax_max_machines(approx, tmp_path / "m.csv", car).read_text().splitlines()
    assert lines[0] == "# v_mps, ax_max_machines_mps2" and "dragcoeff" in lines[1]
    mass = float(lines[1].split("mass ")[1].split(" kg")[0])
    dragcoeff = float(lines[1].split("dragcoeff ")[1].split(" kg/m")[0])
    table = np.array([[float(x) for x in line.split(",")] for line in lines[2:]])
    a0, k = straight_line_drive(car, approx.mu)
    np.testing.assert_allclose(table[:, 1], a0, atol=1e-4)
    v = table[:, 0]
    np.testing.assert_allclose(table[:, 1] - dragcoeff * v**2 / mass, a0 - k * v**2, atol=2e-3)
    with pytest.raises(ParameterError, match="vehicle"):
        export(approx, "ggv", tmp_path / "g.csv", car)


def test_example_ocp_brakes_into_the_corner_at_the_approximations_limit(tmp_path):
    example = runpy.run_path(str(ROOT / "examples" / "05_exported_constraint_in_casadi.py"))
    path = example["export_function"](tmp_path)
    r = example["solve_braking_into_corner"](path)
    approx = load_approximation(data_path("berline-approximation.json"))
    assert r["h_max"] <= 1e-6
    # Steady in the corner (a_x = a_psi = 0): the binding row is the largest a_Y any row allows.
    ay_limit = min([approx.beta_mps2] + [bi / a[1] for a, bi in zip(approx.A, approx.b, strict=True) if a[1] > 0])
    assert r["v_mps"][-1] == pytest.approx(np.sqrt(ay_limit * r["radius_m"]), rel=1e-4)
    # It started faster than that, so it braked on the straight, within a_X^min.
    on_straight = r["s_m"][:-1] < r["straight_m"]
    assert r["ax_mps2"][on_straight].min() < -8.0
    assert np.all(r["ax_mps2"] >= approx.ax_min(r["v_mps"][:-1]) - 1e-6)


def _cli(args):
    """Run a fresh typer app with this module's command as ``nearlimits.server.cli.main`` would."""
    from nearlimits.server.commands import export as export_command

    app = typer.Typer()
    export_command.register(app)

    @app.callback()
    def _root() -> None:
        pass

    try:
        app(args, standalone_mode=False)
    except NearLimitsError as exc:
        print(f"nearlimits: error: {exc}", file=sys.stderr)
        return 2
    return 0


@pytest.mark.parametrize(
    "fmt, name",
    [("casadi", "h.casadi"), ("c", "h.c"), ("json", "h.json"), ("ggv", "ggv.csv"), ("ax-max", "ax_max_machines.csv")],
)
def test_cli_export_writes_each_format(tmp_path, capsys, fmt, name):
    src = str(data_path("berline-approximation.json"))
    assert _cli(["export", "--approximation", src, "--format", fmt, "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / name).stat().st_size > 0 and "9 constraint rows" in capsys.readouterr().out
    if fmt == "c":
        assert (tmp_path / "h.h").exists()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--approximation", "paper", "--format", "acados"], "format"),
        (["--approximation", "/nonexistent/a.json", "--format", "json"], "does not exist"),
        (["--approximation", "paper", "--format", "c"], "a .c file"),
        (["--approximation", "paper", "--format", "json", "--vehicle", "berline"], "ax-max format only"),
    ],
)
def test_cli_export_errors_are_one_line(tmp_path, capsys, args, words):
    assert _cli(["export", *args, "--out", str(tmp_path / "out.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "out.txt").exists()


def test_export_paper_constants_round_trip_through_every_writer(tmp_path):
    paper = paper_approximation()
    written = export(paper, "json", tmp_path / "p.json")
    assert approximation_from_constraint_json(json.loads(written[0].read_text())) == paper
    assert constraint_json(paper)["rows"][:3] == ["ellipse", "ax_min", "ax_max"]
