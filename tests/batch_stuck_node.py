"""A test-only node type for tests/test_trust_cli.py: it sleeps without ever checking for
cancellation (like a node stuck in C code), so only the batch client's hard timeout ends its job.

Workers import it by module name through `nodeibl batch --preload batch_stuck_node` (into their
BUILTINS); the batch client imports it into `batch.PRELOADED`, never into the test process's BUILTINS."""

from __future__ import annotations

import time
from typing import Any

from nodeibl.params import Float
from nodeibl.registry import Input, NodeType, Output, register


@register
class StuckInC(NodeType):
    type_name = "TestStuckInC"
    category = "Test"
    doc = "Sleep `seconds` without a cancellation point, then pass the image through."
    inputs = (Input("image", "image"),)
    outputs = (Output("image", "image"),)
    params = (Float("seconds", 0.0, "how long to sleep", min=0.0),)
    cacheable = False

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        time.sleep(params["seconds"])
        return {"image": inputs["image"]}
