"""SpecularConvolve's GPU pass: the GGX prefilter of `specular.prefilter_level` as a compute shader.

The source chain is numpy's (`specular.source_chain`: solid-angle box mips), written into the
levels of one float cube texture (`cube_store.comp`), sampled trilinearly and seamlessly like
`specular.sample_chain`. The sample set (Hammersley half vectors with n.l > 0, their PDF lods) and
the per-texel frames are computed by the same numpy code as the reference, so the GL result
differs from `prefilter_level` only by the sampler's filtering precision (tests hold it to that).
"""

from __future__ import annotations

import math
from functools import lru_cache

import moderngl
import numpy as np

from . import cubemap, specular
from .gl_owner import GLOwner

_SEAMLESS = 0x884F  # GL_TEXTURE_CUBE_MAP_SEAMLESS


def sample_table(samples: int, roughness: float, source_size: int) -> tuple[np.ndarray, float]:
    """(K, 4) float32 (hx, hy, hz, lod) of the samples with n.l > 0, and sum of their n.l:
    the same terms, in the same order, as `specular.prefilter_level`."""
    alpha = roughness * roughness
    h = specular.ggx_half_vectors(specular.hammersley(samples), alpha)
    nol = 2.0 * h[:, 2] ** 2 - 1.0
    pdf = specular.ggx_d(h[:, 2], alpha) / 4.0
    omega_p = 4.0 * math.pi / (6.0 * source_size ** 2)
    lods = 0.5 * np.log2(1.0 / (samples * pdf) / omega_p) + specular.LOD_BIAS
    keep = nol > 0.0
    table = np.concatenate([h[keep], lods[keep, None]], axis=1).astype(np.float32)
    return table, float(nol[keep].sum())


def frames(size: int) -> np.ndarray:
    """(6 size^2 * 3, 4) float32: n, t, b of every texel centre (numpy's tangent frames)."""
    n = cubemap.face_directions(size).reshape(-1, 3)
    t, b = specular.tangent_frames(n)
    out = np.zeros((len(n), 3, 4), np.float32)
    out[:, 0, :3], out[:, 1, :3], out[:, 2, :3] = n, t, b
    return out.reshape(-1, 4)


class ChainTexture:
    """A source mip chain (N, N/2, ..., 1; N a power of two) as one mipmapped float cube texture."""

    def __init__(self, ctx: moderngl.Context, chain: list[np.ndarray]) -> None:
        from nodeibl.gl import gl_context, texture_cube_levels

        n = chain[0].shape[1]
        self.ctx = ctx
        rgb = [_rgb(faces) for faces in chain]
        tex = texture_cube_levels(rgb) if ctx is gl_context() else None
        self.tex = tex if tex is not None else self._stored(ctx, rgb)
        self.tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self.size = n

    @staticmethod
    def _stored(ctx: moderngl.Context, chain: list[np.ndarray]) -> moderngl.TextureCube:
        """The levels written by `cube_store.comp` into `build_mipmaps`' allocation (where raw GL
        calls are unavailable)."""
        from nodeibl.gl import compute_shader

        n = chain[0].shape[1]
        tex = ctx.texture_cube((n, n), 4, dtype="f4")
        tex.build_mipmaps(0, len(chain) - 1)  # allocates every level; overwritten below
        store = compute_shader("cube_store.comp")
        for level, faces in enumerate(chain):
            m = faces.shape[1]
            rgba = np.zeros((6, m, m, 4), np.float32)
            rgba[..., :3] = faces
            with GLOwner() as own:
                own.add(ctx.buffer(rgba.tobytes())).bind_to_storage_buffer(0)
                tex.bind_to_image(0, read=False, write=True, level=level)
                store["size"] = m
                store.run(group_x=(6 * m * m + 63) // 64)
                ctx.memory_barrier()
        return tex

    def release(self) -> None:
        self.tex.release()

    def __enter__(self) -> ChainTexture:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _rgb(faces: np.ndarray) -> np.ndarray:
    """(6, m, m, 3) float32 of a level: grey broadcast to RGB, a missing third channel 0."""
    c = min(3, faces.shape[3])
    if c == 3 and faces.shape[3] == 3 and faces.dtype == np.float32:
        return faces
    out = np.zeros((*faces.shape[:3], 3), np.float32)
    out[..., :c] = faces[..., :c]
    if c == 1:
        out[..., 1:3] = faces[..., :1]
    return out


UNIFORM_BLOCK_BYTES = 16384  # GL's guaranteed GL_MAX_UNIFORM_BLOCK_SIZE (llvmpipe: 65536)


def _block_samples(ctx: moderngl.Context, count: int) -> int:
    """The sample table's uniform-block length (a power of two >= count, at least 64: few program variants),
    or 0 where it does not fit the context's largest block (the storage-buffer variant then)."""
    n = max(64, 1 << max(0, count - 1).bit_length())
    limit = int(ctx.info.get("GL_MAX_UNIFORM_BLOCK_SIZE", UNIFORM_BLOCK_BYTES))
    return n if 16 * n <= limit else 0


def prefilter_level_gl(env: ChainTexture, size: int, roughness: float, samples: int) -> np.ndarray:
    """One prefiltered level (6, size, size, 3) float32 on the GPU (reference: prefilter_level);
    `env` holds the whole source chain."""
    table, total = sample_table(samples, roughness, env.size)
    return _run_level(env, size, table, total)


def _run_level(env: ChainTexture, size: int, table: np.ndarray, total: float) -> np.ndarray:
    from nodeibl.gl import compute_shader

    ctx = env.ctx
    count = 6 * size * size
    if not len(table):
        return np.zeros((6, size, size, 3), np.float32)
    fr = frames(size)
    block = _block_samples(ctx, len(table))
    prog = compute_shader("specular_prefilter.comp", {"MAX_SAMPLES": block} if block else None)
    with GLOwner() as own:
        rows = table
        if block:
            rows = np.zeros((block, 4), np.float32)
            rows[:len(table)] = table
        bufs = [own.add(ctx.buffer(fr.tobytes())), own.add(ctx.buffer(rows.tobytes())),
                own.add(ctx.buffer(reserve=count * 16))]
        for i, b in enumerate(bufs):
            if i == 1 and block:
                prog["Samples"].binding = 1
                b.bind_to_uniform_block(1)
            else:
                b.bind_to_storage_buffer(i)
        ctx.enable_direct(_SEAMLESS)
        env.tex.use(0)
        prog["env"] = 0
        prog["count"] = count
        prog["nsamples"] = len(table)
        prog["inv_total"] = 1.0 / total
        prog.run(group_x=(count + 63) // 64)
        out = np.frombuffer(bufs[2].read(), np.float32).reshape(6, size, size, 4)
        return np.ascontiguousarray(out[..., :3])


class GLPrefilter:
    """`specular.prefilter`'s chain set up for the GPU, its levels > 0 run on demand (`levels`), so a
    chain whose filtered levels nobody reads costs only its source mips and level 0.

    Only the source mips that some sample reads are uploaded: every lod is at least the smallest
    over all levels' samples, so the texture starts at that mip (lods shifted to match; GL clamps
    at the end of the chain as `sample_chain` does). A 512^2 source read for 256^2 output needs
    its 128^2 mip and below, 1/16 of the upload; only those mips are kept.
    """

    def __init__(self, faces: np.ndarray, size: int, levels: int, samples: int, mapping: str = "linear") -> None:
        chain = specular.source_chain(faces)
        self.roughness = specular.level_roughness(levels, mapping)
        tables = [sample_table(specular.level_samples(samples, i), self.roughness[i], chain[0].shape[1])
                  for i in range(1, levels)]
        lods = [float(t[:, 3].min()) for t, _ in tables if len(t)]
        base = int(min(max(0.0, math.floor(min(lods))) if lods else 0, len(chain) - 1))
        self.tables = []
        for table, total in tables:
            table = table.copy()
            table[:, 3] -= base
            self.tables.append((table, total))
        self.level_zero = specular.level_zero(chain, size)
        self.sizes = [max(1, size >> i) for i in range(1, levels)]
        self._chain = chain[base:]  # the mips some sample reads; chain[0] (the source) is not kept

    @property
    def shapes(self) -> list[tuple[int, int, int, int]]:
        """Shapes of levels 1.. (what `levels` returns)."""
        return [(6, n, n, 3) for n in self.sizes]

    def levels(self, indices: list[int], progress=None) -> list[np.ndarray]:
        """Levels 1 + k for k in `indices` (each (6, n, n, 3) float32), one chain upload for all."""
        from nodeibl.gl import gl_context

        if not indices:
            return []
        out = []
        with ChainTexture(gl_context(), self._chain) as env:
            for done, k in enumerate(indices, 1):
                table, total = self.tables[k]
                out.append(_run_level(env, self.sizes[k], table, total))
                if progress is not None:
                    progress(done / len(indices))
        return out


def prefilter_gl(faces: np.ndarray, size: int, levels: int, samples: int,
                 progress=None, mapping: str = "linear") -> tuple[list[np.ndarray], list[float]]:
    """`specular.prefilter` with every level > 0 computed on the engine's GL context (`GLPrefilter`)."""
    plan = GLPrefilter(faces, size, levels, samples, mapping)
    return [plan.level_zero, *plan.levels(list(range(levels - 1)), progress)], plan.roughness


def dfg_lut_gl(size: int = 64, samples: int = specular.LUT_SAMPLES) -> np.ndarray:
    """`specular.dfg_lut` on the GPU (`dfg_lut.comp`, float32; equal to the numpy table to ~1e-6):
    milliseconds instead of the numpy table's ~0.3-0.8 s, which a one-shot run pays every time.
    A pure function of its arguments, computed once per process (SpecularConvolve's `brdf_lut` and
    the renderer's table are the same 64^2 x 1024 pass: ~35 ms of llvmpipe each in the issue-10 chain)."""
    return _dfg_lut_gl(int(size), int(samples)).copy()


@lru_cache(maxsize=4)
def _dfg_lut_gl(size: int, samples: int) -> np.ndarray:
    from nodeibl.gl import compute_shader, gl_context

    ctx = gl_context()
    prog = compute_shader("dfg_lut.comp")
    with GLOwner() as own:
        pts = own.add(ctx.buffer(specular.hammersley(samples).astype(np.float32).tobytes()))
        out = own.add(ctx.buffer(reserve=size * size * 8))
        pts.bind_to_storage_buffer(0)
        out.bind_to_storage_buffer(1)
        prog["size"] = size
        prog["nsamples"] = samples
        prog.run(group_x=(size * size + 63) // 64)
        lut = np.frombuffer(out.read(), np.float32).reshape(size, size, 2).copy()
    lut.setflags(write=False)
    return lut
