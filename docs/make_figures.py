"""Regenerate the README/docs figures from the example graphs (headless, like `nodeibl run`).

    python docs/make_figures.py            # all graphs in graphs/ -> docs/figures/<name>.png
    python docs/make_figures.py teapot     # just some
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from nodeibl.graph import Graph  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402
from nodeibl.writers import write_value  # noqa: E402


def main(names: list[str]) -> int:
    out_dir = ROOT / "docs" / "figures"
    engine = Engine()  # shared: the probes' cubes and irradiance are computed once for all graphs
    graphs = sorted((ROOT / "graphs").glob("*.json"))
    if names:
        graphs = [g for g in graphs if g.stem in names]
    failed = 0
    for path in graphs:
        graph = Graph.load(path)
        t = time.perf_counter()
        result = engine.evaluate(graph)
        if not result.ok:
            failed += 1
            for _, rep in result.errors():
                print(f"{path.name}: {rep.error}")
            continue
        nid, port = graph.output_ref()
        write_value(result.output(nid, port), out_dir / f"{path.stem}.png")
        print(f"{path.name:34s} -> docs/figures/{path.stem}.png  {time.perf_counter() - t:6.2f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
