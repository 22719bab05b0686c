"""`nodeibl` command line: run, validate, nodes, info (and gui / batch when installed).

Exit codes: 0 ok, 1 graph or input error (one line per problem), 2 usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from .errors import EXIT_ERROR, EXIT_OK, EXIT_USAGE, GraphError, NodeiblError, Problem, UsageError
from .graph import Graph
from .registry import BUILTINS, Registry
from .usage import MAX_EXPOSURE, check_number, memory_size
from .writers import write_report

#: commands parsed without the batch/bake subparsers, whose modules (`nodeibl.batch`, `nodeibl.bake`:
#: ~25 ms of imports) load only when the command line names them or no command (the full help)
_LIGHT_COMMANDS = ("run", "validate", "nodes", "info", "gui")


def _command_word(argv: list[str]) -> str | None:
    """The first word that is not an option: the sub-command (the top level has only flags)."""
    return next((a for a in argv if not a.startswith("-")), None)


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The full parser; with a light `command` named, one without the batch/bake subparsers (the
    same parse for that command, without importing their modules)."""
    p = argparse.ArgumentParser(prog="nodeibl", description="Node-graph image-based lighting.")
    p.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="evaluate a graph headless and write its output")
    run.add_argument("graph", help="graph .json file")
    run.add_argument("-o", "--output", help="write the output here (.png/.jpg/.hdr/.exr/.ktx2/.json)")
    run.add_argument("--node", help="evaluate ID or ID.PORT instead of the graph's output")
    run.add_argument("--set", action="append", default=[], metavar="ID.PARAM=VALUE",
                     help="override a parameter (repeatable)")
    run.add_argument("--cache-dir", help="on-disk cache shared between runs")
    run.add_argument("--report", metavar="REPORT.json", help="write per-node status/timings/stats")
    run.add_argument("--timings", action="store_true", help="print per-node timings as a table")
    run.add_argument("--exposure", type=float, default=0.0, help="exposure (stops) applied when writing -o")
    run.add_argument("--memory-limit", type=float, default=2.0, metavar="GIB",
                     help="refuse input images whose pixels would need more than this (default 2 GiB)")
    run.add_argument("--cache-memory", default="0", metavar="SIZE",
                     help="bound of the in-memory result cache: bytes with a unit (512M, 2G, 1048576B) "
                          "or a plain number of GiB; default 0: a one-shot run reads no result twice")
    run.add_argument("--allow-write", action="append", default=[], metavar="DIR",
                     help="let Save nodes write under DIR too (repeatable); by default they may write "
                          "only under the graph's folder and the current folder")
    run.add_argument("--jobs", type=int, default=None, metavar="N",
                     help="run up to N independent nodes at once (numpy/OpenImageIO nodes on worker "
                          "threads, GL nodes on the main one, within --memory-limit); 1 runs them in "
                          "order; default: the CPU count")
    run.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    val = sub.add_parser("validate", help="check a graph and list every problem")
    val.add_argument("graph")
    val.add_argument("--allow-write", action="append", default=[], metavar="DIR",
                     help="a folder `run --allow-write DIR` would be given (repeatable)")
    nodes = sub.add_parser("nodes", help="list node types with their ports and params")
    nodes.add_argument("--json", action="store_true", help="machine-readable catalogue")
    nodes.add_argument("--markdown", action="store_true", help="the node reference (docs/nodes.md)")
    info = sub.add_parser("info", help="size, channels, luminance range of an image")
    info.add_argument("image")
    info.add_argument("--json", action="store_true")

    gui = sub.add_parser("gui", help="open the node editor")
    gui.add_argument("graph", nargs="?")
    gui.add_argument("--screenshot", metavar="PNG", help="open, evaluate, save a screenshot, exit")
    gui.add_argument("--cache-memory", default="2G", metavar="SIZE",
                     help="bound of the editor's in-memory result cache (512M, 2G, bytes with B; default 2G)")
    if command in _LIGHT_COMMANDS:
        return p
    from .batch import add_batch_parser  # Dask itself is imported only when a batch runs

    add_batch_parser(sub)
    from .bake import add_bake_parser

    add_bake_parser(sub)
    return p


def main(argv: list[str] | None = None, registry: Registry | None = None) -> int:
    """Run one `nodeibl` command; returns its exit code. `registry`: the node catalogue graphs are
    loaded with and `nodes` lists (default: the built-ins; tests pass their own). Only a `run` read
    from the process's own command line (`argv` None) sets the process-wide malloc policy of
    `pages.configure_malloc_reuse`; a program calling `main([...])` keeps its own."""
    for stream in (sys.stdout, sys.stderr):  # non-UTF-8 file names must not crash a message
        try:
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
        except (AttributeError, ValueError):
            pass
    parser = _parser(_command_word(sys.argv[1:] if argv is None else list(argv)))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help, 2 for usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if not args.command:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from .pages import configure_malloc_reuse, configure_numpy_hugepages

    configure_numpy_hugepages()  # no synchronous THP compaction at each big array's first touch
    if args.command == "run" and argv is None:  # this process's own one-shot command line, not a
        configure_malloc_reuse()  # caller's: freed big blocks are reused, not unmapped (nodeibl/pages.py)
    args.registry = registry
    if args.command == "batch":
        from .batch import cmd_batch as handler
    elif args.command == "bake":
        from .bake import cmd_bake as handler
    else:
        handler = {"run": cmd_run, "validate": cmd_validate, "nodes": cmd_nodes, "info": cmd_info,
                   "gui": cmd_gui}[args.command]
    try:
        return handler(args)
    except UsageError as exc:
        print(f"nodeibl {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except GraphError as exc:
        for line in str(exc).splitlines():
            print(f"error: {line}", file=sys.stderr)
        return EXIT_ERROR
    except NodeiblError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - disk full, a folder named as a file...: one line, no traceback
        if args.debug:
            raise
        print(f"error: {describe_exception(exc)}", file=sys.stderr)
        return EXIT_ERROR


def describe_exception(exc: BaseException) -> str:
    """One line for an unexpected exception: an OSError names its file and reason."""
    if isinstance(exc, OSError):
        name = f"{exc.filename}: " if exc.filename else ""
        return f"{name}{exc.strerror or exc}"
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text} (run with --debug for a traceback)"


# ------------------------------------------------------------------------------------------- run


class _ProgressBar:
    """A one-line progress bar on a terminal's stderr, only for runs longer than half a second."""

    def __init__(self) -> None:
        self.enabled = sys.stderr.isatty()
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, node_id: str, fraction: float, message: str) -> None:
        if not self.enabled or time.perf_counter() - self.start < 0.5:
            return
        width = 30
        filled = int(round(fraction * width))
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {fraction * 100:5.1f}% {message[:40]:<40}")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\r" + " " * 80 + "\r")
            sys.stderr.flush()


def cmd_run(args: argparse.Namespace) -> int:
    from .io.paths import check_output_target
    from .scheduler import Engine
    from .writers import write_value

    graph = Graph.load(args.graph, registry=args.registry)
    graph.apply_overrides(args.set)
    problems = graph.problems()
    if problems:
        raise GraphError(problems, args.graph)
    target, port = graph.resolve_target(args.node)
    if args.output:
        check_output_target(args.output, "-o")
    if args.report:
        check_output_target(args.report, "--report")
    refused, _ = write_report(graph, [str(Path.cwd()), *args.allow_write])
    if refused:
        raise GraphError(refused, args.graph)
    check_number("--memory-limit", args.memory_limit, positive=True)
    check_number("--exposure", args.exposure, -MAX_EXPOSURE, MAX_EXPOSURE)
    if args.memory_limit > 2.0**20:
        raise UsageError(f"--memory-limit is in GiB; {args.memory_limit:g} is more than any machine has")
    if args.jobs is not None and not 1 <= args.jobs <= 256:
        raise UsageError(f"--jobs must be between 1 and 256, not {args.jobs}")
    cache_bytes = memory_size(args.cache_memory, "--cache-memory")
    engine = Engine(memory_bytes=cache_bytes, cache_dir=args.cache_dir,
                    memory_limit=int(args.memory_limit * 2**30),
                    allow_write=[str(Path.cwd()), *args.allow_write], diagnostics=bool(args.report),
                    jobs=args.jobs or os.cpu_count() or 2,
                    # nothing cached, no report: no key leaves the process, so files need no digest
                    content_keys=bool(args.cache_dir or cache_bytes or args.report))
    bar = _ProgressBar()
    try:
        result = engine.evaluate(graph, target, progress=bar)
    finally:
        bar.close()
    if args.report:
        from .io.atomic import atomic_write_text
        from .io.jsonio import report_dumps

        atomic_write_text(args.report, report_dumps(result.report_json()) + "\n")
    if args.timings:
        print_timings(graph, result)
    for nid, rep in result.reports.items():
        for msg in rep.messages:
            print(f"note: node '{nid}' ({graph.nodes[nid].type}): {msg}", file=sys.stderr)
    errors = result.errors()
    for _nid, rep in errors:
        print(f"error: {rep.error}", file=sys.stderr)
        if args.debug and rep.traceback:
            print(rep.traceback, file=sys.stderr)
    if errors or not result.ok:
        return EXIT_ERROR
    if args.output:
        value = result.output(target, port)
        written = write_value(value, args.output, args.exposure)
        print(f"wrote {written}", file=sys.stderr)
    return EXIT_OK


def print_timings(graph: Graph, result: Any) -> None:
    rows = [("node", "type", "status", "ms", "bytes")]
    for nid, rep in result.reports.items():
        rows.append((nid, graph.nodes[nid].type, rep.status, f"{rep.seconds * 1000:.1f}", _human(rep.bytes)))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    for j, row in enumerate(rows):
        print("  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True))))
        if j == 0:
            print("  ".join("-" * w for w in widths))
    print(f"total {result.total_seconds * 1000:.1f} ms")


def _human(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


# ------------------------------------------------------------------------------ validate / nodes / info


def cmd_validate(args: argparse.Namespace) -> int:
    try:
        graph = Graph.load(args.graph, registry=args.registry)
    except GraphError as exc:
        for line in str(exc).splitlines():
            print(line)
        return EXIT_ERROR
    problems = graph.problems(require_inputs=True) + path_problems(graph)
    refused, writes = write_report(graph, [str(Path.cwd()), *args.allow_write])
    for p in problems + refused:
        print(f"{args.graph}: {p}")
    for p in writes:
        print(f"{args.graph}: note: {p}")
    if problems or refused:
        return EXIT_ERROR
    print(f"{args.graph}: ok ({len(graph.nodes)} nodes, {len(graph.edges)} edges)")
    return EXIT_OK


def _path_params(graph: Graph):
    """(node, spec, value) for every non-empty path param of the graph."""
    for node in graph.nodes.values():
        params = node.effective_params()
        for spec in node.cls.params:
            if spec.kind == "path" and params.get(spec.name):
                yield node, spec, params[spec.name]


def path_problems(graph: Graph) -> list[Problem]:
    """Input path params that do not name a regular file (checked by stat: a FIFO is never opened)."""
    from .io.paths import input_file_problem, resolve_param_path

    out = []
    for node, spec, value in _path_params(graph):
        if spec.output or node.mute:
            continue
        try:
            why = input_file_problem(resolve_param_path(graph.base_dir, value))
        except NodeiblError as exc:
            why = str(exc)
        if why is not None:
            out.append(Problem(f"node '{node.id}' ({node.type}) param '{spec.name}'", f"{value}: {why}"))
    return out


def cmd_nodes(args: argparse.Namespace) -> int:
    cat = (args.registry or BUILTINS).catalogue()
    if args.json:
        print(json.dumps([cls.describe() for cls in cat.values()], indent=2))
        return EXIT_OK
    if args.markdown:
        print(catalogue_markdown(cat), end="")
        return EXIT_OK
    for cls in cat.values():
        print(f"{cls.type_name}  [{cls.category}]  v{cls.version}")
        print(f"    {cls.doc}")
        for port in cls.inputs:
            extra = " (optional)" if port.optional else ""
            extra += " (multi)" if port.multi else ""
            print(f"    in   {port.name}: {port.type}{extra}")
        for port in cls.outputs:
            print(f"    out  {port.name}: {port.type}")
        for spec in cls.params:
            rng = ""
            if spec.choices:
                rng = " {" + "|".join(spec.choices) + "}"
            elif spec.min is not None or spec.max is not None:
                rng = f" [{'' if spec.min is None else f'{spec.min:g}'}..{'' if spec.max is None else f'{spec.max:g}'}]"
            print(f"    par  {spec.name}: {spec.kind} = {json.dumps(spec.default)}{rng} — {spec.doc}")
        print()
    return EXIT_OK


def catalogue_markdown(cat: dict) -> str:
    """The node reference as Markdown, grouped by category (docs/nodes.md is generated from this)."""
    lines = ["# Node reference", "", "Generated by `nodeibl nodes --markdown`; do not edit by hand.", ""]
    by_cat: dict[str, list] = {}
    for cls in cat.values():
        by_cat.setdefault(cls.category, []).append(cls)
    for category in sorted(by_cat):
        lines += [f"## {category}", ""]
        for cls in by_cat[category]:
            lines += [f"### {cls.type_name}", "", cls.doc, ""]
            if cls.inputs or cls.outputs:
                lines += ["| port | direction | type | notes |", "|---|---|---|---|"]
                for port in cls.inputs:
                    notes = ", ".join(x for x, on in (("optional", port.optional), ("multi", port.multi)) if on)
                    lines.append(f"| `{port.name}` | in | {port.type} | {'; '.join(filter(None, [notes, port.doc]))} |")
                for port in cls.outputs:
                    lines.append(f"| `{port.name}` | out | {port.type} | {port.doc} |")
                lines.append("")
            if cls.params:
                lines += ["| param | type | default | range | doc |", "|---|---|---|---|---|"]
                for spec in cls.params:
                    if spec.choices:
                        rng = " / ".join(f"`{c}`" for c in spec.choices)
                    elif spec.min is not None or spec.max is not None:
                        lo = "" if spec.min is None else f"{spec.min:g}"
                        hi = "" if spec.max is None else f"{spec.max:g}"
                        rng = f"{lo} … {hi}"
                    else:
                        rng = ""
                    lines.append(f"| `{spec.name}` | {spec.kind} | `{json.dumps(spec.default)}` | {rng} | {spec.doc} |")
                lines.append("")
    return "\n".join(lines) + "\n"


def cmd_info(args: argparse.Namespace) -> int:
    from .context import DEFAULT_MEMORY_LIMIT
    from .io.images import read_image
    from .stats import image_stats

    pixels, meta = read_image(Path(args.image), DEFAULT_MEMORY_LIMIT)
    st = image_stats(pixels)
    st["format"] = meta.get("format", "")
    if args.json:
        from .io.jsonio import report_dumps

        print(report_dumps(st))
        return EXIT_OK
    print(f"{args.image}: {st['width']}x{st['height']}, {st['channels']} channels, {st['format']}")
    print(f"  luminance min {st['min_luminance']:.6g}  max {st['max_luminance']:.6g}  mean {st['mean_luminance']:.6g}")
    print(f"  dynamic range {st['dynamic_range_stops']:.2f} stops")
    if st["non_finite_pixels"]:
        print(f"  {st['non_finite_pixels']} non-finite pixels")
    return EXIT_OK


def cmd_gui(args: argparse.Namespace) -> int:
    import os

    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("QT_QPA_PLATFORM"))
    if headless:  # Qt would abort the process; say what to do instead
        if not args.screenshot:
            raise NodeiblError("no display to open the editor on (DISPLAY is not set): run it under "
                               "`xvfb-run -a nodeibl gui ...`, or pass --screenshot PNG for a headless capture")
        os.environ["QT_QPA_PLATFORM"] = "offscreen"  # screenshots work without a display (raster viewer)
    try:
        from .ui.app import run_gui
    except ImportError as exc:
        raise NodeiblError(f"the editor cannot start: {exc}") from None
    return run_gui(args.graph, args.screenshot, memory_size(args.cache_memory, "--cache-memory"))
