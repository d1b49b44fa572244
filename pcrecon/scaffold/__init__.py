"""Scaffolding tubes and toeboards from a scan of a scaffolded facade (seed 002).

Stages, in the order :func:`pcrecon.scaffold.pipeline.detect_scaffold` runs them:

``filter``      statistical outlier filter, 4 cm voxel grid, ground counting image
                with 3x3 local maxima selecting the main building body
``planes``      vertical-constrained RANSAC planes grouped by parallelism and
                distance into building surface / inner row / outer row
``features``    FPFH (Open3D) and multi-scale covariance + facade-context features
``classify``    random forest (scatter / plane / toeboard / tube) stored as a
                compact array forest under ``pcrecon/scaffold/data``
``tubes``       direction-aware region growing (standards, ledgers, transoms) and
                residual RANSAC lines (braces); collinear merge under scaffold
                constraints (standards vertical, ledgers horizontal and split at
                standards, transoms between the rows, braces node to node);
                cylinders: noise-compensated silhouette radius pooled over the
                scaffold (4 cm prior), visibility-aware EM for the axis position
``radius``      laser scans (noise along the rays, decided per scaffold): the
                tube size chosen from the standard catalogue (33.7-76.1 mm) by
                likelihood, axis fitted with the radius fixed; a free radius
                only when the data resolve it (``radius_source``, evidence)
``structure``   elements too sparse to grow (transoms pointing at the scanner)
                found from the standards and ledgers around them
``toeboards``   thin cuboids via alpha shape + rotating calipers; pieces of a bay
                merged, heights from the face (its lower edge at the deck top,
                or a standard board height when a deck edge continues the face)
``evaluate``    seed 002's counts and quality classes against ground truth
``export``      scaffold.json / .ifc / .obj / .png
"""

from __future__ import annotations
