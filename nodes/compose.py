"""Compositing helpers: ContactSheet lays several images out in a labelled grid (the seed's
side-by-side figures: tone mappers, probes, primitives)."""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo.contact_sheet import contact_sheet
from nodeibl.color import DISPLAY_ENCODING
from nodeibl.context import ComputeContext
from nodeibl.datatypes import Image
from nodeibl.params import Color, Int, String
from nodeibl.registry import Input, NodeType, Output, register


def grid(tiles: list[tuple[str, np.ndarray]], columns: int, gap: int, font_size: int,
         background: list[float]) -> np.ndarray:
    """Rows of labelled tiles (each row a contact sheet), left-aligned and stacked top to bottom."""
    columns = columns if columns > 0 else len(tiles)
    rows = [contact_sheet(tiles[i:i + columns], gap=gap, font_size=font_size, background=background)
            for i in range(0, len(tiles), columns)]
    width = max(r.shape[1] for r in rows)
    out = []
    for j, r in enumerate(rows):
        pad = np.empty((r.shape[0], width, 3), np.float32)
        pad[:] = np.asarray(background, np.float32)
        pad[:, :r.shape[1]] = r
        out.append(pad[gap:] if j else pad)  # rows share the gap between them
    return np.concatenate(out, axis=0)


@register
class ContactSheet(NodeType):
    type_name = "ContactSheet"
    category = "Composite"
    doc = "Lay images out side by side in a labelled grid (linear in, linear out; labels drawn in white)."
    inputs = (Input("images", "image", "tiles, in edge order", multi=True),)
    outputs = (Output("image", "image"),)
    params = (
        String("labels", "", "comma-separated label per tile (missing ones are blank)"),
        Int("columns", 0, "tiles per row; 0 puts all in one row", min=0, max=64),
        Int("gap", 8, "pixels between tiles", min=0, max=256),
        Int("font_size", 18, "label height in pixels", min=6, max=128),
        Color("background", [0.02, 0.02, 0.02], "linear colour behind the tiles"),
    )

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        images = inputs["images"]
        if not images:
            raise ValueError("connect at least one image to 'images'")
        labels = [s.strip() for s in params["labels"].split(",")] if params["labels"] else []
        tiles = [(labels[i] if i < len(labels) else "", im.rgb) for i, im in enumerate(images)]
        sheet = grid(tiles, params["columns"], params["gap"], params["font_size"], params["background"])
        ctx.stats.update({"tiles": len(tiles), "width": int(sheet.shape[1]), "height": int(sheet.shape[0])})
        referred = {im.display_referred for im in images}
        if len(referred) > 1:
            ctx.warn("mixing display-referred (tone-mapped) and linear tiles; the sheet is treated as linear")
        meta = {"encoding": DISPLAY_ENCODING} if referred == {True} else {}
        return {"image": Image(sheet, meta)}


    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """The sheet's real size (rows of tiles, gaps, label strips) times three RGB float32 copies
        alive at once (a row's sheet, its padded copy, the stacked result), plus each tile's RGB
        copy -- measured with tracemalloc."""
        from nodeibl.peaks import KIB, image_size

        sizes = [s for s in (image_size(im) for im in inputs.get("images") or []) if s is not None]
        if not sizes:
            return 0
        gap, columns = params["gap"], params["columns"] or len(sizes)
        label_h = int(params["font_size"] * 1.6)
        width = height = 0
        for i in range(0, len(sizes), columns):
            row = sizes[i:i + columns]
            width = max(width, gap + sum(w + gap for _h, w, _c in row))
            height += max(h for h, _w, _c in row) + label_h + gap + (gap if i == 0 else 0)
        tiles = sum(h * w for h, w, _c in sizes)
        return 40 * width * height + 12 * tiles + 64 * KIB
