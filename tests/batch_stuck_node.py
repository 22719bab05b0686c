"""A test-only node type for tests/test_trust_cli.py: it sleeps without ever checking for
cancellation (like a node stuck in C code), so only the batch client's hard timeout ends its job.

Workers import it by module name through `nodeibl batch --preload batch_stuck_node` (into their
BUILTINS); the batch client imports it into `batch.PRELOADED`, never into the test process's BUILTINS."""

from __future__ import annotations

import time
from typing import Any

from batch_node_base import PassThroughTestNode

from nodeibl.params import Float
from nodeibl.registry import register


@register
class StuckInC(PassThroughTestNode):
    type_name = "TestStuckInC"
    doc = "Sleep `seconds` without a cancellation point, then pass the image through."
    params = (Float("seconds", 0.0, "how long to sleep", min=0.0),)

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        time.sleep(params["seconds"])
        return {"image": inputs["image"]}
