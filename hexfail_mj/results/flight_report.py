"""What ``fly`` prints of a flight: the text summary and the JSON document (they consume the record).

Everything is measured already (:mod:`hexfail_mj.results.metrics`, :mod:`hexfail_mj.results.landing`); this
module only words it, in the units the CLIs use (SI; angles in degrees for people, radians in JSON fields named
``_rad``).
"""

from __future__ import annotations

from ..cli import format_set
from .metrics import profile_json

__all__ = ["summary_text", "report_json", "controller_label"]


def report_json(cfg, analysis, v, m, rec, lm, lv, outputs, noise=None, viewer_frames=None) -> dict:
    """The ``fly --json`` document of a flight: its configuration, analysis, verdict, metrics, landing,
    environment and outputs (``outputs``: {"video", "log", "plot"} paths or None)."""
    video, log, plot = outputs["video"], outputs["log"], outputs["plot"]
    return {
        "failed": list(cfg.failed),
        **profile_json(cfg.airframe),
        "min_motor_tau_s": _min_motor_tau_s(cfg),
        "classification": analysis.classification,
        "controller": cfg.controller,
        "lqr": cfg.lqr,
        "px4_airmode": cfg.px4_airmode if cfg.controller == "px4" else None,
        "verdict": v,
        "horizon_s": m["horizon_s"],
        "yaw_rate_growing": m["yaw_rate_growing"],
        "end_reason": rec.end_reason,
        "failures": [f.as_dict() for f in rec.failures],
        "detect": cfg.detect,
        "detections": list(rec.detections),
        "controller_input": rec.controller_input,
        "controller_imu": rec.controller_imu,
        "clipped_commands": rec.clipped_commands,
        "metrics": m,
        "landing": None if lm is None else {"verdict": lv, **lm},
        "yaw_damping_n_m_s": cfg.airframe.yaw_damping,
        "wind_ned_m_s": list(cfg.wind_ned_m_s),
        "turbulence": cfg.turbulence,
        "noise": noise,
        "seed": cfg.seed,
        "steady_yaw_rate_rad_s": _steady_spin(cfg, analysis),
        "video": None if video is None else str(video),
        "log": None if log is None else str(log),
        "plot": None if plot is None else str(plot),
        "viewer_frames": viewer_frames,
    }


def _profile_text(p) -> str:
    j = profile_json(p)
    table1 = "params_differing_from_table1" in j
    diffs = j["params_differing_from_table1" if table1 else "params_differing_from_airframe"]
    diff = ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) else f"{k} {v}" for k, v in diffs.items())
    base = "Table 1" if table1 else f"airframe {p.name}"
    return j["profile"] + (f" (differs from {base} in {diff})" if diff else f" ({base})")


def _min_motor_tau_s(cfg) -> float | None:
    """The motor lag the sampled healthy yaw loop needs with this rotor inertia (Eq 16), or None without J_r."""
    if not cfg.airframe.J_r > 0:
        return None
    from ..analysis.rotor_dynamics import min_motor_tau_s

    return min_motor_tau_s(cfg.airframe, 1.0 / (cfg.steps_per_control * cfg.timestep_s))


def _yaw_loop_note(cfg) -> list[str]:
    need = _min_motor_tau_s(cfg)
    if cfg.lqr != "paper":  # the note is the paper's gain's limit; the actuator-aware design is made for these rotors
        return []
    if need is None or cfg.airframe.motor_tau_s >= need:
        return []
    return [
        f"  note: with J_r = {cfg.airframe.J_r:g} the sampled healthy yaw loop needs a motor lag >= "
        f"{need * 1e3:.1f} ms "
        "(Eq 16); below that it limit-cycles and the healthy vehicle climbs (docs/method.md, 'Spin and wobble')"
    ]


def controller_label(cfg) -> str:
    """The flight's controller in words (fly's summary, compare's table)."""
    if getattr(cfg, "lqr", "paper") != "paper":
        return _controller_label(cfg) + f", {cfg.lqr}-aware LQR"
    return _controller_label(cfg)


def _controller_label(cfg) -> str:
    if cfg.controller == "px4":
        return f"px4 (PX4 allocation, MC_AIRMODE {cfg.px4_airmode})"
    if cfg.controller == "none":
        return "none (healthy allocation, failure never handled)"
    if cfg.controller == "paper" and cfg.detect == "none":
        return "paper, never told of a failure (--detect none: the healthy allocation throughout)"
    if cfg.controller == "paper":
        return "paper (re-trim and allocation, Eq 38/40)"
    if cfg.controller == "indi":
        return "indi (incremental nonlinear dynamic inversion, Smeur et al. 2016; reduced attitude, Sun et al. 2021)"
    return f"{cfg.controller} (Python)"


def summary_text(cfg, analysis, verdict, m, rec, outputs, lm=None, lv=None) -> str:
    """The text summary ``fly`` prints: failures, detections, parameters, analysis, controller, verdict and the
    metrics that apply (a landing's own, or the hover's), and where the outputs went."""
    video, log, plot = outputs["video"], outputs["log"], outputs["plot"]
    ref = f"from the kill at {cfg.reference_s:g} s" if cfg.failed else f"from {cfg.reference_s:g} s"
    growing = " and still growing" if m["yaw_rate_growing"] else ""
    lines = [
        f"failed motors   : {format_set(cfg.failed)}" + (f" (killed at {cfg.at_s:g} s)" if cfg.failed else "")
        if all(f.kind == "total" and f.t_s == cfg.at_s for f in rec.failures)
        else f"failures        : {_failures_text(rec.failures)}",
        f"detection       : {_detections_text(cfg, rec)}",
        f"parameters      : {_profile_text(cfg.airframe)}",
        *_yaw_loop_note(cfg),
        f"analysis        : {analysis.classification} - {analysis.reason}"
        + ("" if all(f.kind == "total" for f in rec.failures) else " (of the total losses only)"),
        f"controller      : {controller_label(cfg)}",
        f"flight          : {verdict} over {m['horizon_s']:g} s ({rec.end_reason} at {rec.t_s[-1]:.2f} s)",
    ]
    if rec.end_reason != "duration" and rec.t_s[-1] < cfg.reference_s:  # nothing flew after the reference
        lines.append(f"  it ended before {ref[5:]}: the healthy vehicle was lost, nothing was measured after")
    elif cfg.land:  # a landing is judged by its touchdown (below); the hover's position errors do not apply
        lines += [
            f"  measured {ref}; state then: {m['kill_position_error_m']:.3f} m from the setpoint, "
            f"tilt {m['kill_tilt_deg']:.2f} deg (the position errors of a hover do not apply to a landing)",
            f"  max tilt                   : {m['max_tilt_deg']:.2f} deg",
            f"  peak rotor speed           : {m['peak_rotor_speed_rad_s']:.0f} rad/s",
            f"  time saturated             : {m['saturated_s']:.3f} s",
        ]
    else:
        spin = _steady_spin(cfg, analysis)
        lines += [
            f"  measured {ref}; state then: {m['kill_position_error_m']:.3f} m from the setpoint, "
            f"tilt {m['kill_tilt_deg']:.2f} deg",
            f"  max deviation after it     : {m['max_position_error_m']:.4f} m",
            f"  final position error       : {m['final_position_error_m']:.4f} m",
            f"  max tilt                   : {m['max_tilt_deg']:.2f} deg",
            f"  final yaw rate             : {m['final_yaw_rate_rad_s']:+.2f} rad/s{growing}"
            + (f" (steady spin M_psi / C = {spin:+.2f} rad/s)" if spin is not None and abs(spin) >= 0.005 else ""),
            f"  peak rotor speed           : {m['peak_rotor_speed_rad_s']:.0f} rad/s",
            f"  time saturated             : {m['saturated_s']:.3f} s",
        ]
    if lm is not None:
        lines += [f"landing         : {lv}"] + (
            [
                f"  touchdown at {lm['touchdown_t_s']:.2f} s: {lm['touchdown_speed_m_s']:.2f} m/s down, "
                f"{lm['touchdown_horizontal_speed_m_s']:.2f} m/s across, tilt {lm['touchdown_tilt_deg']:.1f} deg, "
                f"yaw rate {lm['touchdown_yaw_rate_rad_s']:+.2f} rad/s",
                f"  touchdown point            : {lm['drift_from_kill_m']:.2f} m from the point below the kill "
                f"({lm['drift_m']:.2f} m from below the hover setpoint)",
                f"  tilt at the end            : {lm['final_tilt_deg']:.1f} deg",
            ]
            if lm["touchdown_t_s"] is not None
            else []
        )
    for what, path in (("video", video), ("log", log), ("plot", plot)):
        if path is not None:
            lines.append(f"{what:<16}: {path}")
    return "\n".join(lines)


def _failures_text(failures) -> str:
    kinds = {"total": "total", "stuck": "stuck"}
    return ", ".join(
        f"motor {f.motor} {kinds.get(f.kind, f'keeps {100 * f.effectiveness:g} %')} at {f.t_s:g} s" for f in failures
    )


def _detections_text(cfg, rec) -> str:
    model = cfg.detect + (f" (delay {cfg.detect_delay_s:g} s)" if cfg.detect == "oracle" else "")
    if not rec.detections:
        return f"{model}: nothing reported"
    found = "; ".join(
        f"motors {format_set(d['motors'])} at {d['t_s']:.3f} s (eta "
        + ",".join("stuck" if k == "stuck" else f"{e:.2f}" for e, k in zip(d["effectiveness"], d["kinds"], strict=True))
        + (", false alarm)" if d["delay_s"] is None else f", {1000 * d['delay_s']:.0f} ms after the failure)")
        for d in rec.detections
    )
    return f"{model}: {found}"


def _steady_spin(cfg, analysis) -> float | None:
    """The relaxed-hover spin r = M_psi / C of a yaw-damped flight [rad/s] (None without damping)."""
    C = cfg.airframe.yaw_damping
    return float(analysis.residual_yaw_torque_nm / C) if C > 0 and analysis.classification != "uncontrollable" else None
