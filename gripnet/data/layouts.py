"""What "the same sensor layout" means for a dataset, in one place.

Two recordings share a layout when they read the same cells (mask and grid shape), in the same
unit, at the same frame rate: that is what a model trained on one can be applied to. The name
does not count (left and right insoles of one Tekscan session share ``tekscan_FSCAN`` with
mirror-image masks), nor do region maps. ``gripnet info``, ``gripnet dataset validate`` and
:class:`~gripnet.data.index.DatasetIndex` all group recordings by :func:`layout_key`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from gripnet.sensors import SensorLayout


def layout_key(layout: SensorLayout) -> tuple[str, str, float]:
    """``(mask hash, units, fps)``: equal keys, same layout."""
    return (layout.mask_hash, layout.units, float(layout.fps))


def group_layouts(
    layouts: Mapping[str, SensorLayout],
) -> list[tuple[SensorLayout, list[str]]]:
    """Recording ids by layout (first layout seen for each key), most recordings first."""
    groups: dict[tuple[str, str, float], tuple[SensorLayout, list[str]]] = {}
    for rec_id, layout in layouts.items():
        groups.setdefault(layout_key(layout), (layout, []))[1].append(rec_id)
    return sorted(groups.values(), key=lambda g: (-len(g[1]), g[1][0]))


def describe(layout: SensorLayout) -> str:
    rows, cols = layout.shape
    return (
        f"{layout.name} ({rows}x{cols}, {layout.n_sensels} sensels, mask "
        f"{layout.mask_hash[:12]}, {layout.units}, {layout.fps:g} Hz)"
    )


def _mirror_of(a: SensorLayout, b: SensorLayout) -> str | None:
    """``"rows"``/``"cols"`` when ``b``'s mask is ``a``'s flipped that way, else None."""
    if a.shape != b.shape:
        return None
    if np.array_equal(a.mask[:, ::-1], b.mask):
        return "cols"
    if np.array_equal(a.mask[::-1, :], b.mask):
        return "rows"
    return None


def layouts_problem(layouts: Mapping[str, SensorLayout], where: str = "the dataset") -> str | None:
    """None when all ``layouts`` (recording id -> layout) are one, else what to do about it."""
    groups = group_layouts(layouts)
    if len(groups) < 2:
        return None
    listing = "; ".join(
        f"{describe(lay)}: {len(ids)} recording(s) ({', '.join(ids[:3])}"
        + (", ..." if len(ids) > 3 else "")
        + ")"
        for lay, ids in groups
    )
    first = groups[0][0]
    hints = []
    for lay, ids in groups[1:]:
        how = _mirror_of(first, lay)
        if how is not None and (lay.units, lay.fps) == (first.units, first.fps):
            flip = "top-bottom" if how == "rows" else "left-right"
            hints.append(
                f"re-import {', '.join(ids[:3])}{', ...' if len(ids) > 3 else ''} with "
                f"`--mirror {how}` (its mask is the first layout's flipped {flip}, as a left "
                "hand's is a right hand's)"
            )
    if hints:
        advice = "import each layout into a dataset of its own, or " + "; ".join(hints)
    else:
        advice = (
            "import each layout into a dataset of its own (`--mirror rows|cols` at import "
            "brings a left hand's recordings onto a right hand's layout)"
        )
    return (
        f"{len(groups)} different sensor layouts (mask, units or frame rate) in {where}: "
        f"{listing}. A dataset needs one: {advice}"
    )
