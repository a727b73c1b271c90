"""A campaign's files and console table: campaign.json, campaign.csv, runs.csv.

What the command line (:mod:`hexfail_mj.campaign`) writes of a
:class:`~hexfail_mj.sim.campaign.CampaignResult`: :func:`summary_record` (the
JSON summary: the per-set rows of
:func:`~hexfail_mj.results.campaign_summary.summarize`, the configuration and
how the shards flew), :func:`table` (the per-set table printed), :func:`sets_csv`
(the same rows, one a line), :func:`runs_csv` (one line per run, its numbers
exact), :func:`runs_by_row` (each row's runs, for the plot), each file written
whole or not at all (:func:`write_atomic`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

from ..analysis.campaign_sets import set_key
from ..cli import format_set
from .campaign_summary import by_acai_sign

__all__ = [
    "summary_record",
    "table",
    "sets_csv",
    "runs_csv",
    "runs_by_row",
    "earlier_rate",
    "write_atomic",
    "plot_title",
]


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: a temporary file in the same folder, then renamed."""
    tmp = path.with_name(f".{path.name}.tmp.{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


#: The console table's width budget [characters]: each of its tables fits in it for the usual set names.
TABLE_WIDTH = 100


def _columns(title: str, cols: list[tuple[str, list[str], str]]) -> list[str]:
    """A titled text table: ``cols`` are (header, cells, align '<' or '>'), each as wide as its widest
    entry, two spaces apart."""
    widths = [max([len(h)] + [len(c) for c in cells]) for h, cells, _ in cols]
    out = [title, "  ".join(f"{h:{a}{w}}" for (h, _, a), w in zip(cols, widths, strict=True)).rstrip()]
    for j in range(len(cols[0][1])):
        out.append("  ".join(f"{cells[j]:{a}{w}}" for (_, cells, a), w in zip(cols, widths, strict=True)).rstrip())
    return out


def _pair(q, fmt: str, scale: float = 1.0) -> str:
    """A p50/p95 pair ('-' when there is none)."""
    if q is None or q["p50"] is None:
        return "-"
    return f"{format(scale * q['p50'], fmt)}/{format(scale * q['p95'], fmt)}"


def table(rows) -> str:
    """The per-set tables printed by ``campaign``, each within :data:`TABLE_WIDTH` columns: the outcomes
    (the set's class and ACAI, its runs' verdict counts), the metrics' p50/p95 over the runs, and, with
    detectors, the detection (success rate, delays, missed runs and motors, false alarms). A landing
    campaign counts the landing verdicts instead of the hover's (every landing ends on the floor, which
    the hover verdict calls lost) and adds the touchdown speeds.
    Every number is also in campaign.csv and campaign.json (:func:`sets_csv`, :func:`summary_record`),
    at full precision."""
    landing = bool(rows) and "landing" in rows[0]
    detecting = any("detector" in r for r in rows)
    key = [("failed", [r.get("spec", format_set(r["failed"])) for r in rows], "<")]
    if detecting:
        key.append(("detector", [r.get("detector", "-") for r in rows], "<"))
    if landing:
        names, counts = ("landed", "hard", "crashed"), ("landed", "hard_landing", "crashed")
        count_cells = [[str(r["landing"][c]) for r in rows] for c in counts]
    else:
        names, counts = ("recovered", "yaw sacrificed", "lost"), ("recovered", "yaw_sacrificed", "lost")
        count_cells = [[str(r[c]) for r in rows] for c in counts]
    outcome = (
        key
        + [
            ("class", [r["classification"] for r in rows], "<"),
            ("ACAI", [f"{r['acai']:+.3f}" for r in rows], ">"),
            ("yaw released", [f"{r['acai_yaw_released']:+.3f}" for r in rows], ">"),
            ("runs", [str(r["runs"]) for r in rows], ">"),
        ]
        + [(n, c, ">") for n, c in zip(names, count_cells, strict=True)]
    )
    metrics = key + [
        ("max position error [m]", [_pair(r["max_position_error_m"], ".3g") for r in rows], ">"),
        ("max tilt [deg]", [_pair(r["max_tilt_deg"], ".3g") for r in rows], ">"),
        ("peak rotor [rad/s]", [_pair(r["peak_rotor_speed_rad_s"], ".0f") for r in rows], ">"),
    ]
    if landing:
        metrics.append(("touchdown [m/s]", [_pair(r["landing"]["touchdown_speed_m_s"], ".2f") for r in rows], ">"))
    lines = _columns("outcomes (runs per verdict):", outcome) + [""]
    lines += _columns("metrics (p50/p95 over each set's runs):", metrics)
    if detecting:
        detection = key + [
            ("success", [f"{100 * r['success_rate']:.0f}%" if "success_rate" in r else "-" for r in rows], ">"),
            ("delay p50/p95 [ms]", [_pair(r.get("detection_delay_s"), ".0f", 1000.0) for r in rows], ">"),
            ("missed runs/motors", [f"{r['missed_runs']}/{r['missed']}" if "missed" in r else "-" for r in rows], ">"),
            ("false alarms", [str(r.get("false_alarms", "-")) for r in rows], ">"),
        ]
        lines += [""] + _columns("detection:", detection)
    return "\n".join(lines)


def sets_csv(rows) -> str:
    """campaign.csv: the per-set rows of :func:`~hexfail_mj.results.campaign_summary.summarize`, one a
    line (the metric percentiles, and the landing's and the detector's columns when the rows have them)."""
    keys = ["max_position_error_m", "max_tilt_deg", "peak_rotor_speed_rad_s", "final_position_error_m"]
    head = ["failed", "classification", "acai", "acai_yaw_released", "runs", "recovered", "yaw_sacrificed", "lost"] + [
        f"{k}_{q}" for k in keys for q in ("p50", "p95")
    ]
    landing = bool(rows) and "landing" in rows[0]
    if landing:
        head += ["landed", "hard_landing", "crashed", "airborne", "landing_success_rate"]
        head += ["touchdown_speed_m_s_p50", "touchdown_speed_m_s_p95"]
    detecting = any("detector" in r for r in rows)
    if detecting:
        head += ["detector", "success_rate", "detection_delay_s_p50", "detection_delay_s_p95", "missed", "missed_runs",
                 "false_alarms"]  # fmt: skip
    lines = [",".join(head)]
    for r in rows:
        vals = [
            r.get("spec", "-".join(str(i) for i in r["failed"]) or "none").replace(",", " "),
            r["classification"],
            f"{r['acai']:.6g}",
            f"{r['acai_yaw_released']:.6g}",
            r["runs"],
            r["recovered"],
            r["yaw_sacrificed"],
            r["lost"],
        ] + [f"{r[k][q]:.6g}" for k in keys for q in ("p50", "p95")]
        if landing:
            g = r["landing"]
            vals += [g["landed"], g["hard_landing"], g["crashed"], g["airborne"], f"{g['success_rate']:.6g}"]
            vals += ["" if g["touchdown_speed_m_s"][q] is None else f"{g['touchdown_speed_m_s'][q]:.6g}"
                     for q in ("p50", "p95")]  # fmt: skip
        if detecting:
            d = r["detection_delay_s"]
            vals += [r["detector"], f"{r['success_rate']:.6g}"]
            vals += ["", ""] if d is None else [f"{d['p50']:.6g}", f"{d['p95']:.6g}"]
            vals += [r["missed"], r["missed_runs"], r["false_alarms"]]
        lines.append(",".join(str(v) for v in vals))
    return "\n".join(lines) + "\n"


def summary_record(cfg, result, rate: float | None, rate_of: str | None) -> dict:
    """campaign.json: the airframe, the per-set rows and their grouping by ACAI sign, the
    configuration, and how the runs flew.

    Parameters
    ----------
    cfg : CampaignConfig
        The campaign flown.
    result : CampaignResult
        What :func:`~hexfail_mj.sim.campaign.run_campaign` returned for it.
    rate : float or None
        Simulated seconds per wall-clock second [s/s] (None: no figure).
    rate_of : str or None
        ``"now"`` (the runs flown by this call) or ``"earlier"`` (as recorded when they flew).

    Returns
    -------
    dict
        JSON values only.
    """
    from .metrics import profile_json

    res, rows, sh = result.batch, result.sets, result.shards
    wall, interrupted = res.wall_s, res.interrupted
    return {
        **profile_json(cfg.airframe),
        "sets": rows,
        "by_acai_sign": by_acai_sign(rows),
        "seed": cfg.seed,
        "runs_per_set": cfg.runs,
        "duration_s": cfg.duration_s,
        "detect_delay_s": cfg.detect_delay_s,
        "detect": [label for label, _, _ in cfg.detectors()],
        "kind": cfg.kind,
        "effectiveness_range": cfg.effectiveness_range,
        "second_failure_window_s": cfg.second_failure_window_s,
        "torque_spread_nm": cfg.torque_spread_nm,
        "controller": cfg.controller,
        # a Python controller's rotor commands clipped to [0, omega_max], all kept runs (runs.csv: per run)
        "clipped_commands": None if result.clipped_commands is None else sum(result.clipped_commands),
        "lqr": cfg.lqr,
        "px4_airmode": cfg.px4_airmode if cfg.controller == "px4" else None,
        "land": cfg.land,
        "descent_rate_m_s": cfg.descent_rate_m_s if cfg.land else None,
        "wind_speed_range_m_s": list(cfg.wind_speed_range_m_s),
        "turbulence": cfg.turbulence,
        "noise": None if cfg.noise is None else dataclasses.asdict(cfg.noise),
        "yaw_damping_n_m_s": cfg.airframe.yaw_damping,
        "wall_s": wall,
        "sim_s_per_wall_s": rate,
        "sim_s_per_wall_s_of": rate_of,
        "interrupted": interrupted,
        "executor": result.executor,
        "executor_start_s": sh.start_s,
        "shards": {"size": sh.size, "total": sh.total, "loaded": sh.loaded, "flown": sh.flown},
    }


def runs_csv(cfg, result) -> str:
    """runs.csv: one line per kept run (its index in the draw, set, kill time [s], mass scale, end
    reason, verdict, metrics and landing block; with detectors, kinds, sequences or specs also its
    detector and failures), every number exact (``repr``): equal files mean bit-identical runs."""
    from ..analysis.failures import format_failures

    scenarios, metrics, reasons = result.scenarios, result.metrics, result.reasons
    land_keys = list(result.landings[0]) if result.landings else []
    run_lines = [
        "run,failed,at_s,mass_scale,end_reason,verdict,"
        + ",".join(list(metrics[0] if metrics else []) + [f"landing_{k}" for k in land_keys])
    ]
    # a campaign beyond total losses and the oracle also names each run's detector and failures
    general = cfg.detect != ("oracle",) or cfg.kind != "total" or cfg.second_failure_window_s is not None
    general = general or any(isinstance(f, str) for f in cfg.sets)
    if general:
        run_lines[0] += ",detector,failures"
    clipped = result.clipped_commands  # a Python controller's, per run
    if clipped is not None:
        run_lines[0] += ",clipped_commands"
    labels = result.detectors or [""] * len(scenarios)
    for j, (n, s, m, r, v) in enumerate(zip(result.run_ids, scenarios, metrics, reasons, result.verdicts, strict=True)):
        extra = [result.landings[j][k] for k in land_keys]
        run_lines.append(  # the numbers exact (repr): equal files mean bit-identical runs
            ",".join(
                [str(n), format_set(s.failed).replace(",", "-"), f"{s.at_s:.3f}", f"{s.mass_scale:.4f}", r, v]
                + ["" if x is None else repr(float(x)) for x in m.values()]
                + ["" if x is None else (x if isinstance(x, str) else repr(float(x))) for x in extra]
                + ([labels[j], format_failures(s.failure_list).replace(",", " ")] if general else [])
                + ([str(clipped[j])] if clipped is not None else [])
            )
        )
    return "\n".join(run_lines) + "\n"


def runs_by_row(result) -> list[list[dict]]:
    """The runs of each per-set row of ``result.sets`` (its set and detector): each run's metrics,
    with its landing block in a landing campaign (what :mod:`hexfail_mj.viz.campaign_plot` draws)."""
    scenarios, metrics = result.scenarios, result.metrics
    labels = result.detectors or [""] * len(scenarios)
    lands = result.landings or [{}] * len(metrics)  # a landing campaign plots its touchdowns
    return [
        [
            {**metrics[i], **lands[i]}
            for i, s in enumerate(scenarios)
            if set_key(s) == r.get("spec", tuple(r["failed"])) and r.get("detector", labels[i]) == labels[i]
        ]
        for r in result.sets
    ]


def earlier_rate(path: Path) -> tuple[float | None, str | None]:
    """``(sim_s_per_wall_s, "earlier")`` as the campaign.json at ``path`` recorded it, for a rerun that
    flies nothing (every shard on disk); ``(None, None)`` when there is no figure to keep."""
    try:
        rate = json.loads(path.read_text())["sim_s_per_wall_s"]
    except (OSError, ValueError, KeyError, TypeError):
        return None, None
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        return None, None
    return float(rate), "earlier"


def plot_title(cfg) -> str:
    """campaign.png's title: the vehicle, controller, runs, and the conditions the runs flew in (landing, wind,
    turbulence, sensor noise, ground effect) when they are not the paper's still air."""
    lqr = "" if cfg.lqr == "paper" else f" ({cfg.lqr} LQR)"
    parts = [f"{cfg.airframe.name} airframe, {cfg.controller} controller{lqr}",
             f"{cfg.runs} runs per set, {cfg.duration_s:g} s each",
             f"kills in {cfg.kill_window_s[0]:g}-{cfg.kill_window_s[1]:g} s", f"seed {cfg.seed}"]  # fmt: skip
    if cfg.land:
        parts.append(f"landing at {cfg.descent_rate_m_s:g} m/s")
    if cfg.wind_speed_range_m_s != (0.0, 0.0):
        parts.append(f"wind {cfg.wind_speed_range_m_s[0]:g}-{cfg.wind_speed_range_m_s[1]:g} m/s")
    if cfg.turbulence:
        parts.append(f"{cfg.turbulence} turbulence")
    if cfg.noise is not None:
        parts.append("sensor noise")
    if cfg.ground_effect:
        parts.append("ground effect")
    return ", ".join(parts)
