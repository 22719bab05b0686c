"""nodeibl: node-graph compositing for image-based lighting.

The engine lives here (graph model and file format, port types, params, registry, scheduler and
caches, GL context service, file IO, CLI); algorithms are in `nodeibl.algo`, node types in
`nodeibl.nodes`, shaders in `nodeibl.shaders` and the Qt editor in `nodeibl.ui`.
"""

__version__ = "0.1.0"
