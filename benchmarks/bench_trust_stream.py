"""Issue 12 follow-up benchmarks, ours vs the first pass, interleaved in one run (the machine's speed
drifts), printed as ratios (ours / baseline: below 1 is faster).

1. The numpy fallback .hdr decoder on a 1024x2048 RLE file, file -> float32 scanlines: streaming
   scanline by scanline into the float output (ours) vs reading the whole pixel data, decoding it to
   RGBE bytes and converting (the first pass, its code copied below); time and tracemalloc peak.
2. An Engine evaluation of Constant -> SCurve (numpy, 1024x2048): with the new `peak_bytes` check vs
   with it removed -- what the estimate costs before each node; and one estimate call alone.
3. OCIO DisplayTransform of 2048x1024: chunks reported as they finish (futures) vs the first pass's
   pool.map without progress.

    python benchmarks/bench_trust_stream.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _common import run_times  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

from nodeibl import registry  # noqa: E402
from nodeibl.errors import InputError  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.io.hdr import HdrHeader, decode_stream, read_header, rgbe_to_float  # noqa: E402
from nodeibl.io.images import write_image  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402


# --- the first pass's decoder (whole pixel data in memory), for the baseline ----------------------
def old_decode_pixels(path: Path, data: bytes, header: HdrHeader) -> np.ndarray:
    """Numpy decoder: new-style RLE and flat scanlines -> (scanlines, length, 4) uint8 RGBE in file order."""
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    out = np.empty((n_lines, length, 4), np.uint8)
    buf = np.frombuffer(data, np.uint8)
    pos = header.data_offset
    size = len(buf)
    for y in range(n_lines):
        if pos + 4 > size:
            raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
        b0, b1, b2, b3 = buf[pos:pos + 4]
        rle = 8 <= length < 32768 and b0 == 2 and b1 == 2 and not b2 & 0x80
        if rle and (int(b2) << 8 | int(b3)) != length:  # as Radiance's own reader: not flat data
            raise InputError(f"{path}: run-length scanline {y} declares width {int(b2) << 8 | int(b3)}, "
                             f"the header says {length}")
        if rle:
            pos += 4
            for c in range(4):
                x = 0
                chan = out[y, :, c]
                while x < length:
                    if pos >= size:
                        raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
                    count = int(buf[pos])
                    pos += 1
                    if count > 128:
                        count -= 128
                        if x + count > length or pos >= size:
                            raise InputError(f"{path}: corrupt run-length data at scanline {y}")
                        chan[x:x + count] = buf[pos]
                        pos += 1
                    else:
                        if count == 0 or x + count > length or pos + count > size:
                            raise InputError(f"{path}: corrupt run-length data at scanline {y}")
                        chan[x:x + count] = buf[pos:pos + count]
                        pos += count
                    x += count
        else:
            end = pos + 4 * length
            if end > size:
                raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
            out[y] = buf[pos:end].reshape(length, 4)
            pos = end
    return out


def old_read(path: Path) -> np.ndarray:
    header = read_header(path)
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    with open(path, "rb") as fh:
        data = fh.read(header.data_offset + n_lines * (4 + 8 * length))
    return rgbe_to_float(old_decode_pixels(path, data, header))


def new_read(path: Path) -> np.ndarray:
    header = read_header(path)
    with open(path, "rb") as fh:
        fh.seek(header.data_offset)
        return decode_stream(path, fh, header)


def traced(fn) -> tuple[object, int]:
    import tracemalloc

    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, peak


def best(fn, repeat: int) -> float:
    return min(run_times(fn, repeat))


def interleaved(ours, base, rounds: int = 3, repeat: int = 2) -> tuple[float, float]:
    """Best times of `ours` and `base`, alternating which goes first each round (the allocator and
    caches favour whichever runs second)."""
    a, b = [], []
    for r in range(rounds):
        if r % 2:
            b.append(best(base, repeat))
            a.append(best(ours, repeat))
        else:
            a.append(best(ours, repeat))
            b.append(best(base, repeat))
    return min(a), min(b)


def row(name: str, ours: float, base: float) -> None:
    print(f"{name:44s} {ours * 1000:9.1f} ms {base * 1000:9.1f} ms {ours / base:7.3f}")


def main() -> None:
    print(f"{'case':44s} {'ours':>12s} {'baseline':>12s} {'ratio':>7s}")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "probe.hdr"
        write_image(p, (rng.random((1024, 2048, 3), dtype=np.float32) ** 4) * 20)
        p.write_bytes(p.read_bytes().replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze", 1))  # numpy decoder
        assert np.array_equal(new_read(p), old_read(p))
        ours, base = interleaved(lambda: new_read(p), lambda: old_read(p), rounds=7, repeat=1)
        row("fallback .hdr decode 2048x1024 (stream/whole)", ours, base)
        (_, peak_new), (_, peak_old) = traced(lambda: new_read(p)), traced(lambda: old_read(p))
        print(f"{'  its peak memory, MiB (tracemalloc)':44s} {peak_new / 2**20:9.1f} MiB {peak_old / 2**20:9.1f} MiB "
              f"{peak_new / peak_old:7.3f}")

    g = Graph()
    g.add_node("Constant", "c", {"width": 2048, "height": 1024})
    g.add_node("SCurve", "s", {"backend": "numpy"})
    g.connect("c", "image", "s", "image")
    cls = registry.get("SCurve")
    estimate = cls.peak_bytes

    def with_check() -> None:
        Engine().evaluate(g, "s")

    def without_check() -> None:
        del cls.peak_bytes
        try:
            Engine().evaluate(g, "s")
        finally:
            cls.peak_bytes = estimate

    ours, base = interleaved(with_check, without_check, rounds=7)
    row("Constant -> SCurve 2048x1024 (peak check/none)", ours, base)
    # the check alone (gpu backend: it asks the GL context's texture limit), against one compute
    from nodeibl.datatypes import Image

    inputs = {"image": Image(np.ones((1024, 2048, 3), np.float32))}
    params = {**cls.defaults(), "backend": "gpu"}
    estimate(params, inputs)  # the GL context, once per thread
    check = best(lambda: [estimate(params, inputs) for _ in range(1000)], 3) / 1000
    compute = best(with_check, 3)
    print(f"{'  one peak_bytes call (gpu) / one evaluation':44s} {check * 1e6:9.1f} us {compute * 1000:9.1f} ms "
          f"{check / compute:7.1e}")

    from concurrent.futures import ThreadPoolExecutor

    from nodeibl.algo import ocio

    sel = ocio.resolve("", "", "", "", ocio.DEFAULT_COLORSPACE)
    rgb = rng.random((1024, 2048, 3), dtype=np.float32)

    def old_apply() -> np.ndarray:
        import os

        cpu = ocio.processor(sel).getDefaultCPUProcessor()
        out = np.array(rgb, dtype=np.float32, order="C", copy=True)
        flat = out.reshape(-1, 3)
        workers = min(os.cpu_count() or 1, max(1, len(flat) // ocio.CHUNK))
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(lambda i: cpu.applyRGB(flat[i:i + ocio.CHUNK]), range(0, len(flat), ocio.CHUNK)))
        return out

    ours, base = interleaved(lambda: ocio.apply(sel, rgb, progress=lambda f: None), old_apply)
    row("OCIO 2048x1024 (progress/none)", ours, base)


if __name__ == "__main__":
    try:
        main()
    except InputError as exc:
        sys.exit(f"error: {exc}")
