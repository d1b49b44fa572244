"""Scoring runs over generated buildings: :func:`score_on_seeds` (generate, scan, reconstruct,
:func:`pcrecon.building.evaluate.score` one building per seed) and :func:`aggregate` (the worst
case of each of issue 18's :data:`~pcrecon.building.evaluate.TARGETS` over the seeds)."""

from __future__ import annotations

from pcrecon.building.evaluate import TARGETS, score


def score_on_seeds(reconstruct, seeds, *, step_deg: float = 1.0, stations: bool = True, scan_seed: int = 0,
                   **building_options) -> list:
    """Generate, scan, reconstruct and score one building per seed.

    Parameters
    ----------
    reconstruct : callable(cloud, stations_global or None) -> Building
        The method under test (``stations=False``: it gets None and no ``scan_index``).
    seeds : iterable of int
        :data:`pcrecon.synth.building.TUNING_SEEDS` while developing;
        :data:`~pcrecon.synth.building.HELD_OUT_SEEDS` for reporting only.
    step_deg, stations, scan_seed : scan settings (:func:`pcrecon.synth.building.scan_building`)
    building_options : passed to :func:`pcrecon.synth.building.random_building`

    Returns
    -------
    list of dict
        ``{"seed", "points", "seconds", "score": BuildingScore}`` per seed (``"error"`` instead of
        ``"score"`` when the method raised a :class:`pcrecon.errors.PcreconError`).
    """
    import time

    from pcrecon.errors import PcreconError
    from pcrecon.synth.building import random_building, scan_building

    out = []
    for seed in seeds:
        b = random_building(int(seed), **building_options)
        cloud, st = scan_building(b, seed=scan_seed, step_deg=step_deg, stations=stations)
        t0 = time.perf_counter()
        row = {"seed": int(seed), "points": len(cloud)}
        try:
            found = reconstruct(cloud, st)
        except PcreconError as exc:
            row.update(seconds=time.perf_counter() - t0, error=str(exc))
            out.append(row)
            continue
        row["seconds"] = time.perf_counter() - t0
        row["score"] = score(found, b.truth)
        out.append(row)
    return out


def aggregate(rows: list) -> dict:
    """Worst case over :func:`score_on_seeds` rows: each target's worst value and how many seeds meet it."""
    scored = [r["score"] for r in rows if "score" in r]
    out = {"seeds": len(rows), "errors": sum("error" in r for r in rows), "targets": {}}
    for name, (op, target, _why) in TARGETS.items():
        vals = [s.targets()[name] for s in scored]
        nums = [v["value"] for v in vals if isinstance(v["value"], (int, float)) and not isinstance(v["value"], bool)]
        worst = None
        if nums:
            worst = min(nums) if op == ">=" else max(nums)
        out["targets"][name] = {"target": f"{op} {target}", "met": sum(v["ok"] for v in vals),
                                "of": len(vals), "worst": worst}
    return out
