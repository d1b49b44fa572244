"""Wall openings (doors and windows) from wall points (seed 001, section 2.4.2).

The method of the paper, per vertical face of the interior solid:

1. wall points = points in a buffer zone around the face (paper: 20 cm);
2. project them to the wall's 2D frame (s along the wall, t up) on a grid
   (paper: 2-2.5 cm) and build the *inverse* binary image (empty pixel = 1)
   inside the wall outline;
3. connected components of the empty pixels (OpenCV), small ones dropped;
4. rectangularity test on the row and column histograms of each component
   (enough rows/columns must exceed half of the histogram peak);
5. the four sides refined, corners from their intersections, back to 3D;
6. only openings inside the wall outline are kept (this drops the duplicates
   that protruding frames create on neighbouring faces).

What a product needs beyond the paper, and how it is done here:

* **Automatic parameters.**  The wall surface offset and its noise are measured
  per wall (robust mode + MAD of the point-to-face distances), the surface
  tolerance follows from the noise, the grid from the point spacing on the
  wall (it must exceed the largest gap between neighbouring points, or a
  solid wall looks porous).  Every value used is returned.
* **Asymmetric buffer.**  In front of the face (room side) the buffer is the
  paper's 20 cm: clutter standing against the wall (radiators, shelves) then
  counts as "wall" instead of leaving a hole-shaped shadow.  Behind the face
  it is only a few cm (``closed_leaf_depth``): a closed door leaf sits within a
  few cm of the wall plane and fills its doorway (closed doors are wall), while
  what the scanner sees *through* an opening (the next room, the outdoors, the
  far part of the reveals) does not fill it.
* **Holes versus occlusion shadows.**  Clutter (a cabinet, a partition) in front
  of a wall leaves an empty, often rectangular region on the wall image that
  reaches the floor like a door.  A real opening is pierced: the scanner sees
  *into* the wall there.  Right behind the wall surface (between
  ``surface_tol`` and ``reveal_depth``, a few cm, less than any wall is
  thick) a solid wall has no surface a scanner could measure; a hole has its
  reveals (jambs, sill, lintel: planes across the wall at its border, seen
  from any station inside the room, at least one of them) and frames.  A
  candidate is kept only if enough of its footprint (dilated by two pixels,
  so reveals that project onto its border count) holds such points.  Deeper
  points are no evidence: what is seen through an opening (the next room, the
  outdoors) projects orthogonally onto the wall far from the hole it was seen
  through (behind a cabinet's shadow, say); and a surface parallel to the wall
  inside its thickness that covers the footprint is the wall's own back face
  (seen from outside through another opening), so it is dropped too.
* **In sight of a station.**  With the stations (known or estimated), a shadow
  is told by its cause: every point between a station and the wall hides the
  wall behind it from that station (:func:`in_sight`: the points projected from
  each station onto the wall plane, hiding a spot when about as dense as a surface
  the station samples there; a view too sparse to show a wall counts out; stations
  that do not explain the wall's own points around give no say).  A candidate hidden from every station is
  a shadow, whatever reveal support a neighbouring jamb lends it; a candidate
  without reveals is a hole when sight lines to points behind the wall cross
  it, it is in sight, and no surface within the wall's thickness fills it
  (``seen_through``).
* **Precise sides.**  The pixel outline is only a starting value: each side is
  re-estimated on the ORIGINAL points.  Two estimates: (a) the edge of the
  wall surface (per bin along the side, the last surface point before the
  hole; median over bins; plus half the scan-column spacing, since a
  terrestrial scanner samples a vertical wall in vertical columns), good to
  half a point spacing; (b) the reveal planes across the wall next to it
  (jamb, sill, lintel; the mode of the points behind the surface that spread
  over the side's length and over depth), exact to the noise where the scan
  saw them.  A plane that touches or agrees with the surface edge wins; a
  plane well inside the hole is a frame set into it and is ignored.  Corners
  come out within a few millimetres at usual densities (the paper: about 3 cm).
  Manhattan openings in vertical walls have two vertical and two horizontal
  sides, so the "Hough" line fit of the paper reduces to one offset per side.
* **Coplanar faces.**  The reconstruction may split one wall plane into several
  face rectangles (ceiling steps); they are processed as one image whose
  outline is the union of the rectangles, so a door across a split is found
  once.

Doors reach the floor (the nearest floor :class:`~pcrecon.model.Level` or the
bottom of the face), windows do not.

Limits: an opening must keep a few centimetres (``max(3 px, 6 cm)``) from the
side and top outline of its wall (one that reaches it continues beyond the
face, or sits in a reflex corner whose perpendicular wall closes the image), so
a door jammed into a corner or a window up to the ceiling is not reported.
Sides are located to about half the point spacing where no reveal was seen;
at very coarse scans (spacing of several cm on the walls) corner errors grow
accordingly, and the seen-into-the-wall support of small openings may drop
under ``min_behind_support``.  Windows subdivided by mullions, glass that
returns points, and curtains are not handled (the paper's limits too).

The package, by stage: :mod:`.params` (:class:`OpeningParams`), :mod:`.frame` (wall
frames and planes), :mod:`.passes` (the point passes: selection, surface, split,
spacing, image; speed plumbing in :mod:`.index`), :mod:`.image` (components, tests,
refined rectangles), :mod:`.evidence` (reveals, seen-through), :mod:`.sides` (side
refinement), :mod:`.pipeline` (the whole stage), :mod:`.results`.
"""

from __future__ import annotations

from pcrecon.manhattan.openings.evidence import (IN_SIGHT_MIN, MERGED_HOLE_EMPTY, SEEN_THROUGH_CELL, SEEN_THROUGH_INSET,
                                                 SEEN_THROUGH_MIN_COVER, SEEN_THROUGH_MIN_POINTS,
                                                 SEEN_THROUGH_SAMPLE, SEEN_THROUGH_TRIM, SightLines, in_sight,
                                                 seen_through, sight_mask)
from pcrecon.manhattan.openings.params import DEFAULTS, OpeningParams
from pcrecon.manhattan.openings.pipeline import detect_openings, detect_openings_detailed
from pcrecon.manhattan.openings.results import Candidate, OpeningResult

__all__ = [
    "DEFAULTS", "OpeningParams", "Candidate", "OpeningResult", "detect_openings", "detect_openings_detailed",
    "seen_through", "SightLines", "MERGED_HOLE_EMPTY", "SEEN_THROUGH_CELL", "SEEN_THROUGH_INSET",
    "SEEN_THROUGH_MIN_COVER", "SEEN_THROUGH_MIN_POINTS", "SEEN_THROUGH_SAMPLE", "SEEN_THROUGH_TRIM",
    "in_sight", "sight_mask", "IN_SIGHT_MIN",
]
