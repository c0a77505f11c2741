"""Help texts of the options every command that takes a car shares (``--vehicle``, ``--tire``), so
they read the same everywhere. No imports of the core here: ``nearlimits --help`` stays fast."""

VEHICLE_HELP = (
    "Preset name (berline, bmw_320i), our vehicle JSON file (it may name a tire_file) or a CommonRoad "
    "parameter set (.yaml) (default: berline)."
)
TIRE_HELP = "Pacejka property file (.tir, MF 5.2/6.1/6.2): the car's four tires replaced by this one."
VIABILITY_HELP = (
    "The planners' speed bound: centreline (the friction-ellipse profile of the centreline, the default) or "
    "raceline (the minimum-curvature line's QSS profile, lowered beside the line: faster laps, a few excursions)."
)
MU_HELP = (
    "Road friction coefficient, 0.05 to 1.5: the plant's tires and the planner (the 2DI's approximation, "
    "braking and speed bound, the kinematic planner's friction ellipse) alike."
)
