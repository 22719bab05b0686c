"""Algorithms as plain functions on numpy arrays (and GL passes with numpy references), in the spirit
of OpenImageIO's ImageBufAlgo: node classes in `nodeibl.nodes` stay thin wrappers around these."""
