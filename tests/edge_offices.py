"""One generated office scanned and run through the edge pipeline, shared by the edge tests."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.pipeline import EdgeParams, extract_edges
from pcrecon.synth.edges import ground_truth, office, scan


def office_edges(seed: int, n_points: int = 400_000):
    """``(scene, truth segments, EdgeResult)`` of office ``seed`` scanned with ``n_points``
    points (scan seed = ``seed``), the stations and scan index given as a user would."""
    sc = office(seed)
    cloud = scan(sc, n_points, seed=seed)
    res = extract_edges(np.asarray(cloud.xyz), EdgeParams(), stations=sc.scanners,
                        scan_index=cloud.attributes["scan_index"])
    return sc, ground_truth(sc, cloud), res
