"""Every request and response model of the HTTP API, in one place.

Request fields are named like the CLI flags (``vx``, ``vy``, ``mu``, ``samples``, ``seed``,
``vehicle``) so a user moves between the two without a dictionary. Every size bound is in the
``Field`` so that OpenAPI (/docs) shows it; the settings (``NEARLIMITS_MAX_SAMPLES`` ...) may only
tighten these hard limits. Units: SI, radians; the unit is in each field's name or description.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from nearlimits.storage import TRACK_ID_PATTERN

MAX_SAMPLES = 200_000
"""Hard upper bound on envelope samples per request (the paper uses 10^5)."""
JSON_MAX_SAMPLES = 50_000
"""Beyond this many samples the points only come as npz (``format=npz``)."""
MAX_LAPS = 10
"""Hard upper bound on laps of one drive job."""
MAX_HORIZON_S = 0.5
"""Hard upper bound on the envelope sampling horizon T, s (the paper uses 0.1 s)."""
MAX_OBSTACLES = 50
PLANT_RATE_HZ = 1000.0
"""The closed loop's plant rate (1 ms step): the replanning rate must divide it."""

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"

VehicleSpec = str | dict[str, Any]
"""A preset name ("berline") or a vehicle object with VehicleParams fields (missing ones: berline)."""


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ---------------------------------------------------------------- errors, health
class ErrorItem(BaseModel):
    field: str | None = Field(None, description="Offending field (dotted path), or null when not field-specific.")
    message: str = Field(..., description="What is wrong and the allowed range.")


class ErrorResponse(BaseModel):
    detail: list[ErrorItem]


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str
    active_requests: int = Field(..., description="Envelope/quality computations running or queued right now.")
    jobs_queued: int
    jobs_running: int
    viewer: bool = Field(..., description="Whether the viser 3D views are served at /viewer/.")
    capabilities: dict[str, bool] = Field(
        ...,
        description="Features of this build (envelope, tracks, drive, fitting): "
        "all true; kept for clients that read it.",
    )
    limits: dict[str, int | float] = Field(
        ..., description="This server's bounds (max_samples, max_laps, max_horizon_s, ...)."
    )


# ---------------------------------------------------------------- vehicles
class VehicleSummary(BaseModel):
    name: str
    mass_kg: float
    wheelbase_m: float
    drive: str = Field(..., description="'front', 'rear' or 'all'.")


class VehicleDetail(BaseModel):
    name: str
    params: dict[str, Any] = Field(..., description="All VehicleParams fields, SI units, radians.")
    wheelbase_m: float
    static_wheel_loads_n: list[float] = Field(..., description="FL, FR, RL, RR, N.")
    control_lower: list[float] = Field(..., description="T_f N m, T_r N m, delta rad.")
    control_upper: list[float] = Field(..., description="T_f N m, T_r N m, delta rad.")
    drive: str


# ---------------------------------------------------------------- envelope
class EnvelopeRequest(_Request):
    vx: float = Field(..., ge=0.5, le=100.0, description="Initial longitudinal speed v_x0, m/s.")
    vy: float = Field(0.0, ge=-50.0, le=50.0, description="Initial lateral speed v_y0, m/s (|vy| <= vx).")
    mu: float = Field(1.0, ge=0.05, le=1.5, description="Road friction coefficient.")
    samples: int = Field(10_000, ge=10, le=MAX_SAMPLES, description="Number of uniformly sampled controls.")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Random seed (same seed, same samples).")
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")
    horizon_s: float = Field(0.1, ge=0.01, le=MAX_HORIZON_S, description="Constant-control horizon T, s.")
    precision: Literal["float32", "float64"] = Field("float32", description="Floating-point precision of the rollouts.")
    include_points: bool = Field(
        True, description="Return the accelerations (JSON up to the server's json_max_samples)."
    )

    @field_validator("vy")
    @classmethod
    def _vy_within_vx(cls, vy: float, info: ValidationInfo) -> float:
        vx = info.data.get("vx")
        if vx is not None and abs(vy) > vx:
            raise ValueError(f"|vy| must be <= vx ({vx:g} m/s), got {vy:g}")
        return vy


class Hull(BaseModel):
    vertices: list[list[float]] = Field(..., description="(k, 3) hull vertices: a_X m/s^2, a_Y m/s^2, a_psi rad/s^2.")
    faces: list[list[int]] = Field(..., description="(m, 3) triangles indexing vertices.")


class EnvelopeSummary(BaseModel):
    n: int
    ax_range_mps2: list[float] = Field(..., description="[min, max] of a_X, m/s^2.")
    ay_range_mps2: list[float] = Field(..., description="[min, max] of a_Y, m/s^2.")
    apsi_range_radps2: list[float] = Field(..., description="[min, max] of a_psi, rad/s^2.")
    max_abs_ay_mps2: float
    elapsed_s: float = Field(..., description="Compute time of the sampling (not of this response), s.")
    cached: bool = Field(..., description="True when served from the cache.")


class EnvelopeResponse(BaseModel):
    vehicle: str
    vx: float
    vy: float
    mu: float
    samples: int
    seed: int
    horizon_s: float
    summary: EnvelopeSummary
    hull: Hull
    accelerations: list[list[float]] | None = Field(
        None, description="(n, 3) a_X m/s^2, a_Y m/s^2, a_psi rad/s^2; null when include_points is false."
    )
    units: dict[str, str]


# ---------------------------------------------------------------- approximation
class Approximation(BaseModel):
    """The paper's convex approximation, with the paper's field names (eqs. (8)-(10))."""

    model_config = ConfigDict(extra="forbid")
    alpha: float = Field(..., gt=0.0, le=100.0, description="Ellipse semi-axis along a_X, m/s^2.")
    beta: float = Field(..., gt=0.0, le=100.0, description="Ellipse semi-axis along a_Y, m/s^2.")
    A: list[list[float]] = Field(..., min_length=1, max_length=64, description="Polytope rows over (a_X, a_Y, a_psi).")
    b: list[float] = Field(..., min_length=1, max_length=64, description="Polytope right-hand sides (positive).")
    ax_min: list[float] = Field(
        ..., min_length=1, max_length=6, description="a_X^min(v) coefficients, lowest order first."
    )
    ax_max: list[float] = Field(
        ..., min_length=1, max_length=6, description="a_X^max(v) coefficients, lowest order first."
    )
    v_range_mps: list[float] = Field([5.0, 40.0], min_length=2, max_length=2, description="Fitted speed range, m/s.")
    mu: float = Field(1.0, ge=0.05, le=1.5)
    source: str = Field("custom", max_length=200)


class QualityRequest(_Request):
    approximation: Approximation | None = Field(None, description="Approximation to assess (null: the paper's).")
    vx: float = Field(20.0, ge=0.5, le=100.0, description="Initial longitudinal speed v_x0, m/s.")
    vy: float = Field(0.0, ge=-50.0, le=50.0, description="Initial lateral speed v_y0, m/s (|vy| <= vx).")
    mu: float = Field(1.0, ge=0.05, le=1.5, description="Road friction coefficient.")
    samples: int = Field(10_000, ge=10, le=MAX_SAMPLES, description="Envelope samples to test against.")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")

    _vy_within_vx = field_validator("vy")(EnvelopeRequest._vy_within_vx.__func__)


class QualityResponse(BaseModel):
    vehicle: str
    vx: float
    vy: float
    mu: float
    samples: int
    seed: int
    coverage: float = Field(..., description="Share of sampled accelerations that satisfy every constraint.")
    figures: dict[str, Any] = Field(..., description="Further quality figures (from core.fitting when installed).")
    elapsed_s: float
    cached: bool


class FitRequest(_Request):
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")
    mu: float = Field(1.0, ge=0.05, le=1.5, description="Road friction coefficient.")
    v_min: float = Field(5.0, ge=0.5, le=100.0, description="Lowest speed of the sweep, m/s.")
    v_max: float = Field(40.0, ge=0.5, le=100.0, description="Highest speed of the sweep, m/s.")
    speeds: int = Field(
        4, ge=3, le=16, description="Number of speeds in the sweep (at least 3: a_X^min is a quadratic in v)."
    )
    samples: int = Field(10_000, ge=10, le=MAX_SAMPLES, description="Envelope samples per speed.")
    seed: int = Field(0, ge=0, le=2**31 - 1)

    @field_validator("v_max")
    @classmethod
    def _ordered(cls, v_max: float, info: ValidationInfo) -> float:
        v_min = info.data.get("v_min")
        if v_min is not None and v_max <= v_min:
            raise ValueError(f"must be greater than v_min ({v_min:g} m/s), got {v_max:g}")
        return v_max


# ---------------------------------------------------------------- tracks
class TrackSummary(BaseModel):
    id: str
    name: str
    source: Literal["shipped", "uploaded"]
    length_m: float | None = Field(None, description="Centreline length, m (null when tracks support is missing).")


class TrackDetail(BaseModel):
    id: str
    name: str
    source: Literal["shipped", "uploaded"]
    length_m: float
    n_points: int
    s_m: list[float] = Field(..., description="Arc length of each centreline point, m.")
    x_m: list[float]
    y_m: list[float]
    w_left_m: list[float]
    w_right_m: list[float]
    left_edge: list[list[float]] = Field(..., description="(k, 2) X, Y of the left edge, m.")
    right_edge: list[list[float]] = Field(..., description="(k, 2) X, Y of the right edge, m.")
    frenet_pinch: float = Field(
        ...,
        description="Largest |curvature| x inside width over the lap: the planners' Frenet metric is 1 - this at the "
        "inside edge (0.5 doubles their curvature errors there, 1 is singular).",
    )
    frenet_pinch_s_m: float = Field(..., description="Arc length where frenet_pinch is reached, m.")


# ---------------------------------------------------------------- jobs
class Obstacle(BaseModel):
    model_config = ConfigDict(extra="forbid")
    s_m: float = Field(..., ge=0.0, le=100_000.0, description="Arc length of the centre along the centreline, m.")
    n_m: float = Field(0.0, ge=-50.0, le=50.0, description="Lateral offset of the centre, left positive, m.")
    radius_m: float = Field(1.0, gt=0.0, le=20.0, description="Radius, m.")


class CompareRequest(_Request):
    track: str = Field("spielberg", pattern=TRACK_ID_PATTERN, description="Track id from GET /api/tracks.")
    laps: int = Field(1, ge=1, le=MAX_LAPS, description="Laps to drive.")
    obstacles: list[Obstacle] = Field([], max_length=MAX_OBSTACLES)
    approximation: Approximation | None = Field(None, description="Constraints of the 2DI planner (null: the paper's).")
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")
    replan_hz: float = Field(
        10.0, ge=1.0, le=50.0, description="Replanning rate, Hz; must divide the plant's 1000 Hz (1 ms step) evenly."
    )
    max_time_s: float | None = Field(None, gt=0.0, le=3600.0, description="Stop the simulation after this time, s.")
    distance_m: float | None = Field(
        None, gt=0.0, le=100_000.0, description="Drive this many metres from the start line instead of whole laps."
    )
    mu: float = Field(1.0, ge=0.05, le=1.5, description="Road friction coefficient of the plant.")
    viability: Literal["centreline", "raceline"] = Field(
        "centreline",
        description="The planners' speed bound: the centreline's friction-ellipse profile, or the minimum-curvature "
        "race line's QSS profile, lowered beside the line (faster, but still leaves the track at a few corners).",
    )

    @field_validator("replan_hz")
    @classmethod
    def _divides_plant_rate(cls, replan_hz: float) -> float:
        steps = round(PLANT_RATE_HZ / replan_hz)
        if abs(steps * replan_hz - PLANT_RATE_HZ) > 1e-6 * PLANT_RATE_HZ:
            raise ValueError(f"must divide {PLANT_RATE_HZ:g} Hz (the plant's 1 ms step) evenly, got {replan_hz:g}")
        return replan_hz


class DriveRequest(CompareRequest):
    planner: Literal["2di", "kinematic"] = Field(
        "2di", description="2di: the paper's double integrator; kinematic: bicycle."
    )


JobState = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class JobCreated(BaseModel):
    id: str
    kind: str
    status: JobState
    url: str = Field(..., description="Poll this for progress and the result.")


class JobStatus(BaseModel):
    id: str
    kind: str
    status: JobState
    progress: float = Field(..., ge=0.0, le=1.0)
    created_at: float = Field(..., description="Unix time, s.")
    started_at: float | None = None
    finished_at: float | None = None
    elapsed_s: float | None = None
    error: str | None = None
    result: Any | None = None


class JobSummary(BaseModel):
    id: str
    kind: str = Field(..., description="drive, compare or fit (whichever front end submitted it).")
    status: JobState
    progress: float = Field(..., ge=0.0, le=1.0)
    created_at: float = Field(..., description="Unix time, s.")


# ---------------------------------------------------------------- race lines and trajectory checks
class RaceLineRequest(_Request):
    """A race line as a job (``nearlimits raceline``'s options)."""

    track: str = Field("spielberg", pattern=TRACK_ID_PATTERN, description="Track id from GET /api/tracks.")
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")
    approximation: Approximation | None = Field(None, description="The grip limits (null: the paper's constants).")
    method: Literal["mincurv", "mintime"] = Field(
        "mincurv", description="mincurv: minimum-curvature QP; mintime: minimum-time OCP on the 2DI."
    )
    mu: float | None = Field(
        None, ge=0.05, le=1.5, description="Road friction coefficient (null: the approximation's own)."
    )
    margin_m: float = Field(0.15, ge=0.0, le=5.0, description="Kept between the tires and each track edge, m.")
    step_m: float = Field(4.0, ge=1.0, le=20.0, description="Grid step of the minimum-time OCP, m.")
    drive_curve: bool = Field(
        True, description="Cap a_X^max by the car's straight-line drive at speed (torque less drag); "
        "false: the approximation alone, as in the paper."
    )


class CheckRequest(_Request):
    """A trajectory check as a job (``nearlimits check``'s options), the file given as text."""

    text: str = Field(
        ...,
        min_length=1,
        description="The trajectory file's text: TUM traj_race CSV, x_m,y_m race line, time series CSV/JSON "
        "(t_s, x_m, y_m[, psi_rad, vx_mps]) or a drive's replay JSON (size bound: NEARLIMITS_MAX_UPLOAD_BYTES).",
    )
    filename: str = Field("trajectory", max_length=128, description="Name the report and errors use.")
    track: str | None = Field(
        None, pattern=TRACK_ID_PATTERN, description="Track id: also check the footprint against its edges."
    )
    vehicle: VehicleSpec = Field("berline", description="Preset name or inline vehicle object.")
    approximation: Approximation | None = Field(None, description="The grip limits (null: the paper's constants).")
    mu: float = Field(1.0, ge=0.05, le=1.5, description="Road friction coefficient.")
    simulate: bool = Field(True, description="Also drive it on the 9-DoF car with the tracking controller.")
    hull: bool = Field(False, description="Also compare with sampled envelopes' hulls (one per 5 m/s speed bin).")
    qss_share: float = Field(
        1.0, ge=0.1, le=1.0, description="Race lines without speeds: QSS profile at this share of the limits."
    )
    closed: bool | None = Field(None, description="Loop (true) or open segment (false); null: from the format.")


# ---------------------------------------------------------------- vehicle and tire files (uploads)
class VehicleListItem(VehicleSummary):
    id: str = Field(..., description="What a request's vehicle field takes: a preset's name or an upload's 'v-...'.")
    source: Literal["preset", "uploaded"]


class VehicleFileDetail(VehicleDetail):
    id: str = Field(..., description="A preset's name or an upload's 'v-...' id.")
    source: Literal["preset", "uploaded"]
    format: Literal["preset", "json", "commonroad"] = Field(..., description="What the vehicle was read from.")
    unused: list[str] = Field([], description="Keys of the file the 9-DoF model has no counterpart for.")
    notes: list[str] = Field([], description="What the import assumed (e.g. CommonRoad's tire file merged in).")


class TireSummary(BaseModel):
    id: str = Field(..., description="What a request's tire field takes: a shipped file's stem or an upload's 't-...'.")
    name: str
    source: Literal["shipped", "uploaded"]
    fz_nominal_n: float = Field(..., description="FNOMIN, the nominal wheel load, N.")
    unloaded_radius_m: float = Field(..., description="UNLOADED_RADIUS, m.")
    peak_mu_x: float = Field(..., description="Peak longitudinal friction |F_x|max / F_z at FNOMIN, mu = 1.")
    peak_mu_y: float = Field(..., description="Peak lateral friction |F_y|max / F_z at FNOMIN, mu = 1.")


class TireDetail(TireSummary):
    params: dict[str, float] = Field(
        ..., description="All TireParams fields (SI units, MF coefficients as in the .tir)."
    )
    fittyp: int | None = Field(None, description="FITTYP of the file (6, 21: MF 5.2; 61, 62: MF 6.1/6.2).")
    tyreside: str | None = Field(None, description="TYRESIDE of the file (a RIGHT one is stored mirrored).")
    unused: list[str] = Field([], description="SECTION.KEY entries with a value the force model ignores.")
    notes: list[str] = Field([], description="What the import assumed.")
