"""The verdict on a trajectory: the fast check (``core.trajectory_check``) and, optionally, the drive
(``core.trajectory_drive``), in one report with a JSON form and a Markdown summary.

A trajectory is **feasible** when it asks at most 100 % of every constraint at every point (the
convex approximation at the road's friction and the car's straight-line braking) and, when it was
driven, the car completed it, followed it everywhere (lateral error and speed deficit within their
limits) and, with a track, kept its footprint inside the edges. The sampled hull's usage, when
computed, is reported beside the verdict but does not decide it: the hull is a finite sample of
0.1 s constant controls from states without yaw rate, the approximation the fitted set the
planners use.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._errors import ParameterError, check_mu, check_number
from .approximation import ConvexApproximation
from .speed_profile import GripLimits, qss_speed_profile
from .tracking import braking_capability
from .tracking_calibration import straight_line_drive
from .trajectory_check import FastCheck, Trajectory, fast_check
from .trajectory_drive import DriveCheck, drive_trajectory
from .vehicle import VehicleParams


def _clean(a) -> list:
    """A float array as a JSON list (NaN and inf become None)."""
    return [float(x) if math.isfinite(x) else None for x in np.asarray(a, dtype=float).ravel()]


@dataclasses.dataclass(frozen=True, eq=False)
class CheckReport:
    """Verdict on one trajectory for one vehicle, approximation and friction."""

    feasible: bool
    trajectory: Trajectory
    fast: FastCheck
    drive: DriveCheck | None
    reasons: tuple[str, ...]
    """Why it is not feasible (empty when it is), one sentence each."""
    vehicle_name: str
    approximation_source: str

    @property
    def worst_point(self) -> dict:
        """The point of highest usage: index, s (m), usage, constraint, speed (m/s), asked a_x, a_y, a_psi."""
        i = int(np.argmax(self.fast.usage))
        ax, ay, apsi = (float(x) for x in self.fast.accel[i])
        return {
            "index": i,
            "s_m": float(self.trajectory.s_m[i]),
            "usage": float(self.fast.usage[i]),
            "constraint": self.fast.names[int(self.fast.worst[i])],
            "v_mps": float(self.trajectory.v_mps[i]),
            "ax_mps2": ax,
            "ay_mps2": ay,
            "apsi_radps2": apsi,
        }

    @property
    def time_lost_s(self) -> float | None:
        """Driven time minus planned time, s (None when not driven or not completed)."""
        return None if self.drive is None else self.drive.summary["time_lost_s"]

    def to_dict(self, points: bool = True) -> dict:
        """JSON-ready report; ``points`` adds the per-point arrays (for plots and the circuit view)."""
        tr, fc = self.trajectory, self.fast
        out = {
            "feasible": bool(self.feasible),
            "reasons": list(self.reasons),
            "vehicle": self.vehicle_name,
            "approximation": self.approximation_source,
            "mu": fc.mu,
            "braking_mps2": fc.braking_mps2,
            "trajectory": {
                "points": len(tr),
                "length_m": tr.length_m,
                "planned_time_s": tr.duration_s,
                "closed": tr.closed,
                "max_speed_mps": float(tr.v_mps.max()),
            },
            "worst_point": self.worst_point,
            "max_usage": float(fc.usage.max()),
            "over_limit_share": float(sum(sg["share"] for sg in fc.segments)),
            "segments": fc.segments,
            "hull": None
            if fc.hull_usage is None
            else {
                "max_usage": float(fc.hull_usage.max()),
                "outside_share": float(np.sum(tr.point_length_m[fc.hull_usage > 1.0]) / tr.length_m),
                "bins_mps": list(fc.hull_bins_mps),
            },
            "time_lost_s": self.time_lost_s,
            "drive": None
            if self.drive is None
            else dict(self.drive.summary, segments=self.drive.segments, track_events=self.drive.track_events[:100]),
        }
        if points:
            p = {
                "s_m": _clean(tr.s_m),
                "x_m": _clean(tr.x_m),
                "y_m": _clean(tr.y_m),
                "v_mps": _clean(tr.v_mps),
                "kappa_1pm": _clean(tr.kappa_1pm),
                "ax_mps2": _clean(fc.accel[:, 0]),
                "ay_mps2": _clean(fc.accel[:, 1]),
                "apsi_radps2": _clean(fc.accel[:, 2]),
                "usage": _clean(fc.usage),
                "constraint": [fc.names[int(k)] for k in fc.worst],
            }
            if fc.hull_usage is not None:
                p["hull_usage"] = _clean(fc.hull_usage)
            if self.drive is not None:
                d = self.drive
                p.update(
                    v_achieved_mps=_clean(d.v_achieved_mps),
                    lateral_error_m=_clean(d.lateral_error_m),
                    heading_error_rad=_clean(d.heading_error_rad),
                    side_slip_rad=_clean(d.side_slip_rad),
                    front_slip_angle_ratio=_clean(d.slip_angle_ratio[:, 0]),
                    rear_slip_angle_ratio=_clean(d.slip_angle_ratio[:, 1]),
                    usage_reached=_clean(d.usage_reached),
                    t_achieved_s=_clean(d.t_achieved_s),
                    not_followed=[bool(x) for x in d.not_followed],
                )
            out["points"] = p
        return out

    def to_markdown(self) -> str:
        """A short human summary: verdict, worst point, segments over the limit, the drive's figures."""
        tr, w = self.trajectory, self.worst_point
        lines = [
            f"# Trajectory check: {'FEASIBLE' if self.feasible else 'NOT FEASIBLE'}",
            "",
            f"{len(tr)} points, {tr.length_m:.0f} m ({'closed' if tr.closed else 'open'}), planned "
            f"{tr.duration_s:.2f} s; vehicle {self.vehicle_name}, mu {self.fast.mu:g}, approximation: "
            f"{self.approximation_source}.",
            "",
        ]
        lines += [f"- {r}" for r in self.reasons] + ([""] if self.reasons else [])
        lines.append(
            f"Worst point: s = {w['s_m']:.1f} m, {100 * w['usage']:.1f} % of {w['constraint']} at "
            f"{w['v_mps']:.1f} m/s (a_x {w['ax_mps2']:.2f}, a_y {w['ay_mps2']:.2f} m/s^2, "
            f"a_psi {w['apsi_radps2']:.2f} rad/s^2)."
        )
        if self.fast.segments:
            lines += [
                "",
                "| from s (m) | to s (m) | length (m) | share of lap | peak usage | at s (m) | constraint |",
                "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
            ]
            lines += [
                f"| {g['start_s_m']:.1f} | {g['end_s_m']:.1f} | {g['length_m']:.1f} | {100 * g['share']:.1f} % | "
                f"{100 * g['peak_usage']:.1f} % | {g['peak_s_m']:.1f} | {g['constraint']} |"
                for g in self.fast.segments
            ]
        if self.fast.hull_usage is not None:
            lines += ["", f"Sampled hull (complete set): at most {100 * self.fast.hull_usage.max():.0f} % of it."]
        if self.drive is not None:
            d = self.drive.summary
            lost = "n/a" if d["time_lost_s"] is None else f"{d['time_lost_s']:+.2f} s"
            lines += [
                "",
                f"Driven on the 9-DoF car: {d['end_reason']} after {d['distance_m']:.0f} m; time lost {lost}; "
                f"max lateral error {d['max_lateral_error_m']:.2f} m (RMS {d['rms_lateral_error_m']:.2f}); max "
                f"side-slip {math.degrees(d['max_side_slip_rad']):.1f} deg; max slip angle / peak: front "
                f"{d['max_slip_angle_ratio'][0]:.2f}, rear {d['max_slip_angle_ratio'][1]:.2f}; not followed on "
                f"{100 * d['not_followed_share']:.1f} % of the lap"
                + ("" if d["left_track"] is None else f"; left the track: {'yes' if d['left_track'] else 'no'}")
                + f"; {d['real_time_factor']:.1f}x real time.",
            ]
        return "\n".join(lines) + "\n"


def _reasons(fc: FastCheck, drive: DriveCheck | None) -> list[str]:
    out = [
        f"asks {100 * g['peak_usage']:.1f} % of {g['constraint']} at s = {g['peak_s_m']:.1f} m "
        f"(over 100 % from {g['start_s_m']:.1f} to {g['end_s_m']:.1f} m)"
        for g in fc.segments
    ]
    if drive is not None:
        d = drive.summary
        if not d["completed"]:
            out.append(f"the car did not complete it: {d['end_reason']} after {d['distance_m']:.0f} m")
        for g in drive.segments:
            out.append(
                f"the car could not follow from s = {g['start_s_m']:.1f} to {g['end_s_m']:.1f} m "
                f"("
                + (
                    "not reached"
                    if not g["reached"]
                    else f"speed up to {100 * g['max_speed_error']:.0f} % off "
                    f"the plan, lateral error up to {g['max_lateral_error_m']:.2f} m"
                )
                + ")"
            )
        if d["left_track"]:
            out.append(
                f"the car left the track ({len(drive.track_events)} excursions, deepest "
                f"{d['max_track_violation_m']:.2f} m)"
            )
    return out


def check_trajectory(
    traj: Trajectory,
    vehicle: VehicleParams,
    approximation: ConvexApproximation,
    mu: float = 1.0,
    track=None,
    simulate: bool = True,
    hull: bool = False,
    hull_samples: int = 5000,
    lateral_limit_m: float = 1.0,
    speed_tolerance: float = 0.10,
    progress=None,
    cancel=None,
) -> CheckReport:
    """Judge ``traj``: the fast check, and the drive when ``simulate`` (see the module doc)."""
    if not isinstance(simulate, bool):
        raise ParameterError("simulate", f"must be true or false, got {simulate!r}")
    fc = fast_check(traj, vehicle, approximation, mu, hull=hull, hull_samples=hull_samples)
    drive = None
    if simulate:
        drive = drive_trajectory(
            traj,
            vehicle,
            approximation,
            mu,
            track=track,
            lateral_limit_m=lateral_limit_m,
            speed_tolerance=speed_tolerance,
            progress=progress,
            cancel=cancel,
        )
    reasons = _reasons(fc, drive)
    return CheckReport(
        feasible=not reasons,
        trajectory=traj,
        fast=fc,
        drive=drive,
        reasons=tuple(reasons),
        vehicle_name=vehicle.name,
        approximation_source=approximation.source,
    )


def qss_trajectory(
    x_m,
    y_m,
    vehicle: VehicleParams,
    approximation: ConvexApproximation,
    mu: float = 1.0,
    share: float = 1.0,
    smoothing_m: float | None = None,
) -> Trajectory:
    """A closed line (points in m) with the QSS speed profile (``core.speed_profile``) of ``share`` of the
    approximation at friction mu (every bound, the car's braking and its drive at speed scaled by
    share), computed on the line's own smoothed arc length and curvature, so the check reads the same
    geometry the profile used."""
    share = check_number("share", share, 0.1, 1.0)
    mu = check_mu(mu)
    opts = {} if smoothing_m is None else {"smoothing_m": smoothing_m}
    x, y = np.asarray(x_m, float), np.asarray(y_m, float)
    line = Trajectory.from_path(x, y, v_mps=np.full(x.shape, 10.0), closed=True, **opts)
    a0, k = straight_line_drive(vehicle, mu)
    limits = GripLimits(approximation.at_friction(mu * share), share * braking_capability(vehicle, mu),
                        drive_curve=(share * a0, share * k))
    prof = qss_speed_profile(line.s_m, line.kappa_1pm, line.length_m, limits)
    # the smoothed points, interpolated exactly: the same geometry again, not smoothed twice
    return Trajectory.from_path(line.x_m, line.y_m, v_mps=prof.v_mps, closed=True, smoothing_m=0.0)


__all__ = ["CheckReport", "check_trajectory", "qss_trajectory"]
