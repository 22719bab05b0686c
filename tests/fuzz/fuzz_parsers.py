"""Mutation fuzzing of the HDR (OpenImageIO + numpy fallback) and OBJ readers -- not part of the CI
suite (pytest does not collect this file: no test_ prefix).

    python tests/fuzz/fuzz_parsers.py --inputs 100000 [--seed 1] [--target hdr|obj|both]

Seeds: small RLE and flat Radiance files (both magics, both orientations), small OBJ files with every
face form. Each input is a seed with 1-8 random mutations (bit flips, byte runs, inserted/deleted
spans, header-line edits, numeric-token edits, truncation). A crash is any exception other than the
readers' own InputError (a clean refusal), a numpy warning (run with -W error::RuntimeWarning), or
non-finite decoded data; the script prints counts and the first crashing inputs, and exits 1 when
there was any crash."""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from nodeibl.algo.obj import load_obj  # noqa: E402
from nodeibl.errors import InputError  # noqa: E402
from nodeibl.io.hdr import decode_pixels, read_hdr, read_header  # noqa: E402
from nodeibl.io.images import write_image  # noqa: E402

LIMIT = 64 * 2**20  # a small memory limit: huge declared sizes must be refused, not allocated


def hdr_seeds(folder: Path) -> list[bytes]:
    rng = np.random.default_rng(0)
    out = []
    for w, h in ((16, 8), (9, 3), (40, 2), (7, 5)):
        p = folder / "s.hdr"
        write_image(p, rng.random((h, w, 3), dtype=np.float32) * 10)
        data = p.read_bytes()
        out += [data, b"#?RGBE" + data[len(b"#?RADIANCE"):]]
        end = data.index(b"\n\n") + 2
        nl = data.index(b"\n", end)
        flat = np.zeros((h, w, 4), np.uint8) + rng.integers(0, 255, (h, w, 4), dtype=np.uint8)
        out.append(data[:end] + f"-Y {h} +X {w}\n".encode() + flat.tobytes())
        out.append(data[:end] + f"+X {w} -Y {h}\n".encode() + flat.tobytes())  # transposed
        out.append(data[:end].replace(b"FORMAT=", b"EXPOSURE=0.5\nFORMAT=") + data[end:nl + 1] + data[nl + 1:])
        out.append(data.replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze"))
    return out


def obj_seeds() -> list[bytes]:
    base = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nvn 0 1 0\n"
    faces = ["f 1 2 3\nf 1 3 4\n", "f 1/1 2/2 3/3 4/4\n", "f 1//1 2//1 3//2\n", "f 1/1/1 2/2/1 3/3/1 4/4/2 5/1/1\n",
             "f -5 -4 -3\n", "o x\ng y\ns 1\nusemtl m\nf 1 2 5\n# c\nf 2 3 5 \\\n 4\n"]
    out = [(base + f).encode() for f in faces]
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    poly = "".join(f"v {np.cos(a) * (1 + (i % 2))} {np.sin(a) * (1 + (i % 2))} 0\n" for i, a in enumerate(t))
    out.append((poly + "f " + " ".join(str(i + 1) for i in range(40)) + "\n").encode())
    return out


TOKENS = [b"0", b"-1", b"1e400", b"nan", b"inf", b"99999999999999999999999", b"-0", b"2", b"1/1/1", b"//",
          b"\x00", b"\\", b"\n", b" ", b"#", b"f", b"v", b"vt", b"vn", b"\xff", b"65535", b"-Y", b"+X",
          b"EXPOSURE=1e-40", b"EXPOSURE=inf", b"FORMAT=", b"\n\n", b"\x02\x02", b"\x80", b"\x00\x10"]


def mutate(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        op = rng.randrange(8)
        n = len(b)
        pos = rng.randrange(n + 1) if n else 0
        if op == 0 and n:      # bit flip
            b[min(pos, n - 1)] ^= 1 << rng.randrange(8)
        elif op == 1 and n:    # random byte
            b[min(pos, n - 1)] = rng.randrange(256)
        elif op == 2:          # insert a token
            b[pos:pos] = rng.choice(TOKENS)
        elif op == 3 and n:    # delete a span
            del b[pos:pos + rng.randint(1, 16)]
        elif op == 4:          # truncate
            del b[pos:]
        elif op == 5 and n:    # duplicate a span
            span = b[pos:pos + rng.randint(1, 64)]
            b[pos:pos] = span * rng.randint(1, 4)
        elif op == 6:          # a run of one byte value
            b[pos:pos] = bytes([rng.choice((0, 2, 128, 255, rng.randrange(256)))]) * rng.randint(1, 300)
        elif op == 7 and n:    # overwrite with a token
            tok = rng.choice(TOKENS)
            b[pos:pos + len(tok)] = tok
    return bytes(b)


def run_hdr(path: Path) -> None:
    try:
        img, _ = read_hdr(path, LIMIT)
        if not np.isfinite(img).all():
            raise AssertionError("non-finite pixels decoded from an RGBE file")
    except InputError:
        pass
    data = path.read_bytes()  # the numpy decoder directly too (OpenImageIO serves most valid files)
    try:
        header = read_header(path, data[:65536])
        if header.width * header.height <= 1 << 20:
            decode_pixels(path, data, header)
    except InputError:
        pass


def run_obj(path: Path) -> None:
    try:
        mesh = load_obj(path)
        arrays = [getattr(mesh, f) for f in ("positions", "normals", "uvs") if hasattr(mesh, f)]
        if not all(np.isfinite(a).all() for a in arrays):
            raise AssertionError("non-finite mesh data from a finite OBJ file")
    except InputError:
        pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=100_000, help="inputs per target")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--target", choices=("hdr", "obj", "both"), default="both")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="nodeibl-fuzz-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None))
    targets = [("hdr", hdr_seeds(tmp), run_hdr, ".hdr"), ("obj", obj_seeds(), run_obj, ".obj")]
    total_crashes = 0
    for name, seeds, fn, ext in targets:
        if args.target not in (name, "both"):
            continue
        path = tmp / f"in{ext}"
        crashes: list[tuple[bytes, str]] = []
        t0 = time.perf_counter()
        for i in range(args.inputs):
            data = mutate(rng.choice(seeds), rng)
            path.write_bytes(data)
            try:
                fn(path)
            except Exception:  # noqa: BLE001 - that is what we count
                crashes.append((data, traceback.format_exc(limit=3)))
                if len(crashes) <= 3:
                    (tmp / f"crash_{name}_{i}{ext}").write_bytes(data)
        dt = time.perf_counter() - t0
        print(f"{name}: {args.inputs} inputs, {len(crashes)} crashes, {dt:.1f} s ({args.inputs / dt:.0f}/s)")
        for data, tb in crashes[:3]:
            print(f"  crash on {len(data)} bytes:\n{tb}")
        total_crashes += len(crashes)
    print(f"inputs kept in {tmp}" if total_crashes else "0 crashes")
    if not total_crashes:
        for f in tmp.iterdir():
            f.unlink()
        tmp.rmdir()
    return 1 if total_crashes else 0


if __name__ == "__main__":
    sys.exit(main())
