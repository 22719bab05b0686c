"""Build of nodeibl's one compiled module (nodeibl/_kernels.c); everything else is in pyproject.toml.

The extension is optional: without a C compiler the install still succeeds and nodeibl uses its
numpy implementations (nodeibl/algo/kernels.py says which one runs). -ffp-contract=off keeps every
float32 operation that picks a texel identical to the numpy path's (no fused multiply-add).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "nodeibl._kernels",
            ["nodeibl/_kernels.c"],
            extra_compile_args=["-O3", "-std=c11", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math"],
            optional=True,
        )
    ]
)
