"""The eval's shape-aware centres: the cylinder and sphere fits of the pipeline.

The fits and the masked depth points live in :mod:`vlaskills.perception.centre`
(``localize_pose`` uses them through :func:`~vlaskills.perception.centre.shape_centre`);
the eval scores them with the *true* shape class (:mod:`.runner`), so what it reports
is the fit alone, not the label lookup.
"""

from __future__ import annotations

from ..perception.centre import ShapeFit, fit_centre, surface_points

__all__ = ["ShapeFit", "fit_centre", "surface_points"]
