"""``bench``'s figure of a user controller's campaign: the cost per control step of its two forms.

The same campaign (Table 1's hexacopter losing motor 1, ``n`` runs) flown three
ways: by the compiled paper controller (the runs in MuJoCo's batch,
``CHUNK_STEPS`` steps per call), by examples/pd_controller.py in the per-run
form (one Python call per run and control step) and by examples/pd_batched.py
in the batched form (one call per control step for every run), both one batch
call per control period (:mod:`hexfail_mj.sim.user_batch`). Reported per
control step of the whole campaign and per run and step, with the ratios to the
compiled controller taken within each repeat (medians).
"""

from __future__ import annotations

import statistics
from pathlib import Path

__all__ = ["user_campaign"]

#: The examples a user copies (in the source tree).
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def user_campaign(n: int, repeats: int, duration_s: float = 1.0) -> dict:
    """Wall time per control step [us] of a campaign of ``n`` runs of ``duration_s`` at 1 kHz flown by
    the compiled paper controller, the per-run PD example and its batched form, and their ratios."""
    from .sim.campaign import CampaignConfig, draw_scenarios, fly_shard

    forms = {
        "paper": "paper",
        "per_run": f"{EXAMPLES / 'pd_controller.py'}:make",
        "batched": f"{EXAMPLES / 'pd_batched.py'}:make_batch",
    }
    base = CampaignConfig(sets=((1,),), runs=n, seed=0, duration_s=duration_s, kill_window_s=(0.3, 0.5))
    scen = draw_scenarios(base)
    steps = int(round(duration_s / 0.001)) + 1
    cfgs = {k: CampaignConfig(**{**_fields(base), "controller": c}) for k, c in forms.items()}
    for cfg in cfgs.values():  # warm: the compiled code loaded, the modules imported
        fly_shard(cfg, scen[:2], threads=0)
    per: dict[str, list] = {k: [] for k in forms}
    for _ in range(repeats):
        for k, cfg in cfgs.items():
            per[k].append(fly_shard(cfg, scen, threads=0).wall_s / steps * 1e6)
    us = {k: statistics.median(v) for k, v in per.items()}

    def ratio(a: str, b: str) -> float:
        return statistics.median(x / y for x, y in zip(per[a], per[b], strict=True))

    return {
        "n_runs": n,
        "step_us": us,  # wall time per control step of the whole campaign
        "run_step_us": {k: v / n for k, v in us.items()},
        "per_run_vs_paper": ratio("per_run", "paper"),
        "batched_vs_paper": ratio("batched", "paper"),
        "per_run_vs_batched": ratio("per_run", "batched"),
    }


def _fields(cfg) -> dict:
    import dataclasses

    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}


def describe(u: dict) -> str:
    """bench's line for :func:`user_campaign`'s figures."""
    s = u["step_us"]
    return (
        f"user ctl    : campaign of {u['n_runs']} runs, per control step: compiled paper {s['paper']:.0f} us, "
        f"batched PD {s['batched']:.0f} us ({u['batched_vs_paper']:.1f}x), per-run PD {s['per_run']:.0f} us "
        f"({u['per_run_vs_paper']:.1f}x; {u['per_run_vs_batched']:.1f}x the batched form)"
    )
