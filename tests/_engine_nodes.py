"""Test-only node types for the scheduler tests, in their own catalogue `REGISTRY` (the built-ins plus
these): nothing is added to the process-wide `BUILTINS`. Never shipped."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from nodeibl.datatypes import Image
from nodeibl.params import Bool, Float, Path
from nodeibl.registry import BUILTINS, Input, NodeType, Output

CALLS: Counter[str] = Counter()


class TestSource(NodeType):
    type_name = "TestSource"
    doc = "a 2x2 image of `value`; counts its calls"
    outputs = (Output("image", "image"),)
    params = (Float("value", 1.0, "pixel value"), Path("path", "", "optional file whose digest is part of the key"))

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        CALLS[ctx.node_id] += 1
        return {"image": Image(np.full((2, 2, 3), params["value"], np.float32))}


class TestAdd(NodeType):
    type_name = "TestAdd"
    doc = "adds `offset`; optionally fails; `b` is an optional second image added in"
    inputs = (Input("a", "image"), Input("b", "image", optional=True))
    outputs = (Output("image", "image"),)
    params = (Float("offset", 0.0, "added to every pixel"), Bool("fail", False, "raise an error"))

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        CALLS[ctx.node_id] += 1
        if params["fail"]:
            raise ValueError("asked to fail")
        px = inputs["a"].pixels + np.float32(params["offset"])
        if inputs["b"] is not None:
            px = px + inputs["b"].pixels
        ctx.stats["mean"] = float(px.mean())
        return {"image": Image(px)}


class TestSum(NodeType):
    type_name = "TestSum"
    doc = "sums any number of images (multi input)"
    inputs = (Input("images", "image", multi=True),)
    outputs = (Output("image", "image"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        CALLS[ctx.node_id] += 1
        total = np.zeros((2, 2, 3), np.float32)
        for im in inputs["images"]:
            total = total + im.pixels
        return {"image": Image(total)}


class TestSlow(NodeType):
    type_name = "TestSlow"
    doc = "loops, checking for cancellation"
    inputs = (Input("a", "image"),)
    outputs = (Output("image", "image"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        CALLS[ctx.node_id] += 1
        for i in range(100):
            ctx.progress(i / 100, "looping")
        return {"image": inputs["a"]}


class TestSH(NodeType):
    type_name = "TestSH"
    doc = "an SH value (to test type mismatches)"
    outputs = (Output("sh", "sh"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        from nodeibl.datatypes import SH

        return {"sh": SH(np.zeros((9, 3)))}


#: the built-ins plus the test node types above: pass it to Graph(...), Graph.from_json/load, cli.main
REGISTRY = BUILTINS.extended(TestSource, TestAdd, TestSum, TestSlow, TestSH)
