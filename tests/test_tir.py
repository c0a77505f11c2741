"""Pacejka .tir property files: exact round trip of the book tire, SI units, tolerance of real-world
syntax, errors naming the key, TYRESIDE mirroring as the car mounts tires, physical checks."""

import dataclasses
import math

import numpy as np
import pytest

from nearlimits.core import STATE_NAMES, ParameterError, TireParams, berline, magic_formula_forces, wheel_forces
from nearlimits.core.model import initial_state
from nearlimits.storage.files import data_path
from nearlimits.storage.tir import (
    CAMBER_ONLY,
    MIRRORED,
    PLACEMENT,
    mirror_tire,
    parse_tir,
    read_tir,
    tir_text,
    write_tir,
)

BOOK_TIR = data_path("tires", "pacejka-2006-205-60R15.tir")


def _grid():
    kappa, alpha, fz = np.meshgrid(
        np.linspace(-0.4, 0.4, 17),
        np.linspace(-0.3, 0.3, 13),
        np.array([500.0, 2500.0, 4000.0, 6500.0, 9000.0]),
        indexing="ij",
    )
    return kappa.ravel(), alpha.ravel(), fz.ravel()


def _forces(tire, kappa, alpha, fz, mu=1.0):
    fx, fy = magic_formula_forces(kappa, alpha, fz, mu, tire)
    return np.asarray(fx), np.asarray(fy)


def test_book_tire_written_and_read_back_gives_identical_forces(tmp_path):
    path = write_tir(tmp_path / "book.tir", TireParams(), "book tire", width_m=0.205)
    back = read_tir(path)
    assert back.tire == TireParams() and back.fittyp == 61 and back.tyreside == "LEFT"
    assert back.width_m == 0.205 and back.notes == ()
    assert sorted(back.unused) == sorted(".".join(PLACEMENT[name]) for name in CAMBER_ONLY)  # zero camber
    k, a, z = _grid()
    for mu in (1.0, 0.6):
        fx0, fy0 = _forces(TireParams(), k, a, z, mu)
        fx1, fy1 = _forces(back.tire, k, a, z, mu)
        assert np.array_equal(fx0, fx1) and np.array_equal(fy0, fy1)
    # A real tire: several kN at the peak, and the force opposes the slide (ISO).
    assert fx0.max() > 4000.0 and _forces(back.tire, 0.0, 0.1, 4000.0)[1] < -3000.0


def test_shipped_book_tir_is_the_writer_output_of_the_reference_set():
    text = BOOK_TIR.read_text()
    assert parse_tir(text).tire == TireParams()
    body = text[text.index("[MDI_HEADER]") :]
    assert body == tir_text(TireParams(), width_m=0.205)
    comment = "\n".join(line[2:] for line in text.splitlines() if line.startswith("$ "))
    assert text == tir_text(TireParams(), comment, width_m=0.205)


def test_every_coefficient_survives_the_round_trip():
    # Distinct odd values in every field, so a swapped or dropped key cannot go unnoticed.
    base = TireParams()
    changed = {}
    for i, f in enumerate(dataclasses.fields(TireParams)):
        value = getattr(base, f.name)
        changed[f.name] = value * (1.0 + 1e-3 * (i + 1)) + (1e-4 * (i + 1) if value == 0 else 0)
    tire = TireParams(**changed)
    assert parse_tir(tir_text(tire)).tire == tire


MM_KN_DEG = """$---------- a hand-written MF 6.2 file in mm, kN and degrees
! old-style comment line
[MDI_HEADER]
FILE_TYPE = 'tir'   $ trailing comment
[UNITS]
LENGTH = 'mm'
FORCE = 'kN'
ANGLE = 'deg'
MASS = 'kg'
TIME = 'second'
[MODEL]
FITTYP = 62  $ MF 6.2
TYRESIDE = 'Left'
ROAD_INCREMENT =
[DIMENSION]
UNLOADED_RADIUS = 313.0
WIDTH = 205
[VERTICAL]
FNOMIN = 4.0
[VERTICAL_FORCE_RANGE]
FZMIN = 0.1
FZMAX = 10
[SLIP_ANGLE_RANGE]
ALPMIN = -15
ALPMAX = 15
[LONG_SLIP_RANGE]
KPUMIN = -1.5
KPUMAX = 1.5
[SHAPE]
{radial width}
 1.0    0.0
 1.0    0.4
[A_SECTION_FROM_THE_FUTURE]
WHATEVER = "text with $ and ! inside"
"""


def _coefficient_lines(tire: TireParams) -> str:
    text = tir_text(tire)
    return text[text.index("[SCALING_COEFFICIENTS]") :]


def test_units_are_converted_to_si_and_odd_syntax_is_tolerated():
    t = parse_tir(MM_KN_DEG + _coefficient_lines(TireParams()) + "[ALIGNING_COEFFICIENTS]\nQBZ1 = 10.0\n")
    assert t.tire == TireParams()  # 4.0 kN and 313 mm are the book's 4000 N and 0.313 m
    assert t.width_m == pytest.approx(0.205)
    assert t.fittyp == 62
    assert t.ranges["fz_range_n"] == pytest.approx((100.0, 10000.0))
    assert t.ranges["alpha_range_rad"] == pytest.approx((-math.radians(15.0), math.radians(15.0)))
    assert t.ranges["kappa_range"] == (-1.5, 1.5)
    assert "ALIGNING_COEFFICIENTS.QBZ1" in t.unused and "A_SECTION_FROM_THE_FUTURE.WHATEVER" in t.unused
    # Camber-only coefficients are stored but reported: the model runs at zero camber.
    assert "LATERAL_COEFFICIENTS.PKY6" in t.unused and "LATERAL_COEFFICIENTS.PCY1" not in t.unused
    assert t.header["FILE_TYPE"] == "tir"


def test_mf52_file_without_pky4_uses_the_52_stiffness_law():
    absent_in_52 = ("PKY4", "PKY5", "PKY6", "PKY7", "PEY5", "RBX3", "RBY4")
    lines = [ln for ln in tir_text(TireParams()).splitlines() if not ln.startswith(absent_in_52)]
    text = "\n".join(lines).replace("FITTYP                       = 61", "FITTYP = 21")
    t = parse_tir(text)
    assert t.fittyp == 21 and t.tire.pKy4 == 2.0 and t.tire.pKy6 == 0.0 and t.tire.rBx3 == 0.0
    k, a, z = _grid()
    book_52 = dataclasses.replace(TireParams(), pKy5=0.0, pKy6=0.0, pKy7=0.0, pEy5=0.0, rBx3=0.0, rBy4=0.0)
    fy_book = _forces(book_52, k, a, z)[1]
    assert np.array_equal(_forces(t.tire, k, a, z)[1], fy_book)


@pytest.mark.parametrize(
    "drop, field",
    [
        ("PKY1", "LATERAL_COEFFICIENTS.PKY1"),
        ("FNOMIN", "VERTICAL.FNOMIN"),
        ("QSY1", "ROLLING_COEFFICIENTS.QSY1"),
        ("RHX1", "LONGITUDINAL_COEFFICIENTS.RHX1"),
        ("FITTYP", "MODEL.FITTYP"),
        ("UNLOADED_RADIUS", "DIMENSION.UNLOADED_RADIUS"),
    ],
)
def test_a_missing_key_the_model_needs_is_an_error_naming_it(drop, field):
    text = "\n".join(ln for ln in tir_text(TireParams()).splitlines() if not ln.startswith(drop + " "))
    with pytest.raises(ParameterError) as err:
        parse_tir(text)
    assert err.value.field == field


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("PDX1", "-0.2", "LONGITUDINAL_COEFFICIENTS.PDX1"),  # no longitudinal peak
        ("PCX1", "0.0", "LONGITUDINAL_COEFFICIENTS.PCX1"),  # no shape, no peak
        ("PCY1", "2.3", "LATERAL_COEFFICIENTS.PCY1"),  # force reverses at large slip
        ("PKY1", "14.95", "LATERAL_COEFFICIENTS.PKY1"),  # cornering stiffness sign mistake
        ("PKY2", "-2.13", "LATERAL_COEFFICIENTS.PKY2"),
        ("PDX2", "-1.5", "LONGITUDINAL_COEFFICIENTS.PDX2"),  # friction gone at double load
        ("FNOMIN", "4.0e6", "VERTICAL.FNOMIN"),  # absurd nominal load
        ("LMUY", "0.0", "SCALING_COEFFICIENTS.LMUY"),
        ("FITTYP", "7", "MODEL.FITTYP"),
        ("TYRESIDE", "'MIDDLE'", "MODEL.TYRESIDE"),
        ("PEX1", "'abc'", "LONGITUDINAL_COEFFICIENTS.PEX1"),
        ("LENGTH", "'furlong'", "UNITS.LENGTH"),
    ],
)
def test_physically_impossible_or_malformed_values_name_the_key(key, value, field):
    lines = [f"{key} = {value}" if ln.startswith(key + " ") else ln for ln in tir_text(TireParams()).splitlines()]
    with pytest.raises(ParameterError) as err:
        parse_tir("\n".join(lines), source="car.tir")
    assert err.value.field == field


def test_tireparams_refuses_a_tire_without_peak_or_with_positive_cornering_stiffness():
    with pytest.raises(ParameterError, match=r"tire\.pCx1"):
        TireParams(pCx1=-1.0)
    with pytest.raises(ParameterError, match=r"tire\.pKy1"):
        TireParams(pKy1=5.0)
    with pytest.raises(ParameterError, match=r"tire\.fz_nominal_n.*\[100, 100000\] N"):
        TireParams(fz_nominal_n=10.0)
    # The CommonRoad convention (pDy1 > 0 with pKy1 < 0) is the same physical tire sign: accepted.
    t = TireParams(pDy1=0.99, pDy2=-0.145, rVy1=-0.053, rVy2=0.073)
    assert _forces(t, 0.0, 0.1, 4000.0)[1] < -3000.0


def test_duplicate_key_is_an_error():
    with pytest.raises(ParameterError, match=r"LATERAL_COEFFICIENTS\.PCY1"):
        parse_tir(tir_text(TireParams()) + "[LATERAL_COEFFICIENTS]\nPCY1 = 1.2\n")


def _right_file() -> str:
    return tir_text(TireParams()).replace("TYRESIDE                     = 'LEFT'", "TYRESIDE = 'RIGHT'")


def test_right_file_is_mirrored_into_the_left_convention():
    right = parse_tir(_right_file())
    assert right.tyreside == "RIGHT"
    raw = TireParams()  # the same coefficients read as a right-hand tire
    for name in MIRRORED:
        assert getattr(right.tire, name) == -getattr(raw, name)
    assert mirror_tire(right.tire) == raw
    # Left convention = the right tire seen in a mirror: F_x(k, a) = F_x,R(k, -a), F_y(k, a) = -F_y,R(k, -a).
    k, a, z = _grid()
    fx_l, fy_l = _forces(right.tire, k, a, z)
    fx_r, fy_r = _forces(raw, k, -a, z)
    np.testing.assert_allclose(fx_l, fx_r, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fy_l, -fy_r, rtol=1e-12, atol=1e-9)
    # The shifts are not symmetric, so the mirror is not the identity.
    assert abs(_forces(right.tire, 0.0, 0.0, 4000.0)[1] - _forces(raw, 0.0, 0.0, 4000.0)[1]) > 50.0


def test_car_with_a_right_file_puts_exactly_that_tire_on_its_right_wheels():
    right_tire = TireParams()  # what the RIGHT file describes
    car = berline().replace(tire=parse_tir(_right_file()).tire)
    state = np.array(initial_state(car, 20.0, 1.5, np.float64))
    state[STATE_NAMES.index("yaw_rate")] = 0.3  # rad/s: each wheel its own slip angle
    state[STATE_NAMES.index("omega_fl")] *= 1.02  # a driving slip on the front-left wheel
    w = {key: np.asarray(v) for key, v in wheel_forces(car, state, np.array([300.0, 0.0, 0.05]), 1.0).items()}
    for i in (1, 3):  # FR, RR: the file's tire as it is
        fx, fy = _forces(right_tire, w["kappa"][i], -w["alpha"][i], w["fz"][i])
        np.testing.assert_allclose([w["fxw"][i], w["fyw"][i]], [fx, fy], rtol=1e-9, atol=1e-6)
    for i in (0, 2):  # FL, RL: its mirror image
        fx, fy = _forces(right_tire, w["kappa"][i], w["alpha"][i], w["fz"][i])
        np.testing.assert_allclose([w["fxw"][i], w["fyw"][i]], [fx, -fy], rtol=1e-9, atol=1e-6)


def test_shipped_commonroad_tire_reads_and_is_a_real_tire():
    t = read_tir(data_path("tires", "commonroad-adams.tir"))
    fx, _ = _forces(t.tire, np.linspace(0.0, 0.3, 61), 0.0, 4000.0)
    _, fy = _forces(t.tire, 0.0, np.linspace(0.0, 0.3, 61), 4000.0)
    # Peaks near mu = p_dx1 = 1.17 and p_dy1 = 1.05 of the load, lateral force opposing the slide.
    assert fx.max() == pytest.approx(1.1739 * 4000.0, rel=2e-3)
    assert fy.min() == pytest.approx(-1.0489 * 4000.0, rel=2e-3)


def test_missing_file_and_oversized_file_are_one_line_errors(tmp_path):
    from nearlimits.core import NearLimitsError

    with pytest.raises(NearLimitsError, match="does not exist"):
        read_tir(tmp_path / "none.tir")
    big = tmp_path / "big.tir"
    big.write_text("$" * 1_000_001)
    with pytest.raises(NearLimitsError, match="larger than"):
        read_tir(big)


@pytest.mark.slow
def test_a_grippier_tire_file_widens_the_envelope():
    """Same car, same seeded controls, 20 m/s: CommonRoad's tire (mu_y 1.05 at every load, stiffer
    in cornering) against the book's (mu_y 0.99 - 0.145 dfz) reaches larger lateral accelerations."""
    from nearlimits.core.envelope import sample_envelope
    from nearlimits.core.fitting import fit_ellipse

    out = {}
    for name in ("pacejka-2006-205-60R15.tir", "commonroad-adams.tir"):
        car = berline().replace(tire=read_tir(data_path("tires", name)).tire)
        # 256 samples, the sampler's smallest batch (test_api_vehicles.ENVELOPE_SAMPLES, the same programs)
        accel = np.asarray(sample_envelope(car, 20.0, 0.0, 1.0, 256, seed=0).accel, dtype=float)
        out[name] = (np.abs(accel[:, 1]).max(), fit_ellipse(accel)[1])
    book, grippy = out["pacejka-2006-205-60R15.tir"], out["commonroad-adams.tir"]
    assert grippy[0] > 1.08 * book[0] and grippy[1] > 1.08 * book[1]
