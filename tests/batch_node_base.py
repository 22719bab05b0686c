"""The shared declaration of the batch tests' worker-side node types (`batch_crash_node`,
`batch_stuck_node`): one image in, the same image out, never cached (each run must happen).

Imported by bare module name, like the node modules themselves (the tests folder is on the
workers' `sys.path`), or as `tests.batch_node_base` from a test. Not registered itself; never part of the package.
"""

from __future__ import annotations

from nodeibl.registry import Input, NodeType, Output


class PassThroughTestNode(NodeType):
    """Base of the test node types that do something to their process, then pass the image on."""

    category = "Test"
    inputs = (Input("image", "image"),)
    outputs = (Output("image", "image"),)
    cacheable = False
