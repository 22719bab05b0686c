"""ContactSheet: tile placement, grid layout and labels."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.datatypes import Image
from nodeibl.testing import run_node


def tile(value: float, h: int = 10, w: int = 12) -> Image:
    return Image(np.full((h, w, 3), value, np.float32))


def test_tiles_are_copied_exactly_in_order():
    out, ctx = run_node("ContactSheet", {"images": [tile(0.25), tile(0.5), tile(0.75)]}, gap=4,
                        background=[0.0, 0.0, 0.0])
    img = out["image"].pixels
    assert ctx.stats["tiles"] == 3
    assert img.shape[1] == 4 + 3 * (12 + 4)
    for i, v in enumerate([0.25, 0.5, 0.75]):
        x = 4 + i * 16
        assert np.all(img[4:14, x:x + 12] == v)
        assert np.all(img[4:14, x + 12:x + 16] == 0.0)  # the gap shows the background


def test_grid_columns_and_labels():
    out, _ = run_node("ContactSheet", {"images": [tile(1.0)] * 5}, columns=2, labels="a,b,c", gap=2,
                      font_size=12, background=[0.0, 0.0, 0.0])
    img = out["image"].pixels
    one_row, _ = run_node("ContactSheet", {"images": [tile(1.0)] * 2}, gap=2, font_size=12,
                          background=[0.0, 0.0, 0.0])
    row_h = one_row["image"].height
    assert img.shape[0] == 3 * row_h - 2 * 2  # three rows sharing their gaps
    assert img.shape[1] == one_row["image"].width
    label_strip = img[2 + 10:row_h - 2, 2:14]
    assert label_strip.max() > 0.5  # the label 'a' was drawn


def test_needs_an_image():
    with pytest.raises(ValueError, match="at least one image"):
        run_node("ContactSheet", {"images": []})


def test_display_referred_tiles_make_a_display_referred_sheet():
    disp = Image(np.full((4, 4, 3), 0.5, np.float32), {"encoding": "display"})
    out, ctx = run_node("ContactSheet", {"images": [disp, disp]})
    assert out["image"].meta == {"encoding": "display"} and not ctx.messages
    out, ctx = run_node("ContactSheet", {"images": [disp, tile(0.5)]})
    assert out["image"].meta == {} and "mixing" in ctx.messages[0]
