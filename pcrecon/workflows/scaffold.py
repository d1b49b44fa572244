"""Scaffold jobs: detect + reconstruct + export, and training of the shipped classifier."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.io.atomic import owns_outputs
from pcrecon.progress import Progress, report

#: training scenes of the shipped model: (seed, bays, lifts, density); evaluation
#: scenes (tests, bench) use seeds >= 1000, never these
TRAINING_SCENES = tuple(
    (seed, 2 + seed % 2, 2 + (seed // 2) % 2, (1200.0, 2000.0, 3000.0)[seed % 3])
    for seed in range(1, 11)
)
OUTPUTS = ("scaffold.json", "scaffold.ifc", "scaffold.obj", "building_only.laz", "labelled.laz",
           "scaffold.png")


@owns_outputs("outdir", ("scan", "model_path"), OUTPUTS)
def run_scaffold(scan, outdir, params=None, model_path=None, progress: Progress | None = None,
                 png: bool = True) -> dict:
    """Read ``scan``, detect the scaffold, write every output into ``outdir``.

    Outputs (written atomically, all or none): ``scaffold.json`` (tubes: axis end
    points, radius, role; toeboards: centre, axes, size), ``scaffold.ifc`` (an
    IfcElementAssembly of IfcMember tubes and IfcPlate toeboards, schema-validated),
    ``scaffold.obj``, ``building_only.laz`` (the scan without scaffold points),
    ``labelled.laz`` (classification per point, see ``classes`` in the JSON, plus
    extra dimensions ``scaffold_element`` and ``seed_class``) and ``scaffold.png``.

    Returns a summary dict (counts, timings, output paths).
    """
    from pcrecon import io
    from pcrecon.io.atomic import atomic_dir
    from pcrecon.scaffold import classify
    from pcrecon.scaffold.export import write_ifc, write_json, write_obj, write_png
    from pcrecon.scaffold.pipeline import detect_scaffold

    report(progress, "reading", 0.0)
    cloud = io.read(scan)
    model = classify.load(model_path) if model_path else None
    result = detect_scaffold(cloud, params, model=model, progress=_scaled(progress, 0.02, 0.85))
    outdir = Path(outdir)
    report(progress, "writing outputs", 0.86)
    with atomic_dir(outdir) as tmp:
        write_json(tmp / "scaffold.json", result, source=str(scan))
        write_ifc(tmp / "scaffold.ifc", result, source=str(scan) if Path(str(scan)).is_file() else None)
        write_obj(tmp / "scaffold.obj", result)
        io.write(tmp / "building_only.laz", cloud.subset(~result.scaffold_mask))
        io.write(tmp / "labelled.laz", cloud.with_attributes(
            classification=result.labels, scaffold_element=result.element,
            seed_class=result.seed_class))
        if png:
            write_png(tmp / "scaffold.png", result, cloud.xyz)
    report(progress, "done", 1.0)
    roles = {}
    for t in result.tubes:
        roles[t.role] = roles.get(t.role, 0) + 1
    return dict(tubes=len(result.tubes), toeboards=len(result.toeboards), roles=roles,
                scaffold_points=int(result.scaffold_mask.sum()), points=len(cloud),
                outputs=[str(outdir / n) for n in OUTPUTS if png or n != "scaffold.png"],
                stats=result.stats, result=result)


def _scaled(progress, lo, hi):
    if progress is None:
        return None
    return lambda stage, f: progress(stage, lo + (hi - lo) * f)


def training_scenes(scenes=TRAINING_SCENES):
    """Generate the training scenes (deterministic)."""
    from pcrecon.synth.scaffold import make_scaffold_scene

    for seed, bays, lifts, density in scenes:
        yield make_scaffold_scene(seed, bays=bays, lifts=lifts, density=density)


def train(out=None, feature_set: str | None = None, scenes=TRAINING_SCENES, n_trees: int = 40,
          max_leaf_nodes: int = 600, seed: int = 0, progress: Progress | None = None):
    """Train the scaffold classifier on generated labelled scaffolds and save it.

    Deterministic: the same arguments give a byte-identical model file.  The
    default output is the shipped model, ``pcrecon/scaffold/data/scaffold_forest.npz``.
    Returns (path, Forest).
    """
    from pcrecon.scaffold import classify
    from pcrecon.scaffold.features import DEFAULT_SET, FEATURE_SETS
    from pcrecon.scaffold.pipeline import ScaffoldParams, training_data

    feature_set = feature_set or DEFAULT_SET
    if feature_set not in FEATURE_SETS:
        raise InvalidParameter(f"feature set must be one of {FEATURE_SETS}, got {feature_set!r}")
    if not scenes:
        raise InvalidParameter("training needs at least one scene")
    report(progress, "generating scenes and features", 0.0)
    Xs, ys = [], []
    for k, scene in enumerate(training_scenes(scenes)):
        X, y = training_data([scene], feature_set, ScaffoldParams(), seed=seed + k)
        Xs.append(X)
        ys.append(y)
        report(progress, f"scene {k + 1}/{len(scenes)}", 0.8 * (k + 1) / len(scenes))
    X, y = np.vstack(Xs), np.concatenate(ys)
    report(progress, "fitting the random forest", 0.8)
    meta = dict(feature_set=feature_set, scenes=len(scenes), samples=len(y), n_trees=n_trees,
                max_leaf_nodes=max_leaf_nodes, seed=seed, voxel=ScaffoldParams().voxel,
                class_counts=np.bincount(y, minlength=4).tolist())
    forest = classify.fit(X, y, feature_set, n_trees=n_trees, max_leaf_nodes=max_leaf_nodes,
                          seed=seed, meta=meta)
    path = Path(out) if out is not None else classify.MODEL_PATH
    forest.save(path)
    report(progress, "done", 1.0)
    return path, forest
