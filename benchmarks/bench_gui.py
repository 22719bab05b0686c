"""Editor responsiveness: time to open a 200-node graph, and the latency from a parameter slider
drag to the viewport showing the new result (goals: < 1 s; SCurve slider over a 1024x1024 render
<= 100 ms at p90 on llvmpipe).

Baseline for the latency: the engine alone re-evaluating the same change headless (what the GUI
cannot beat); the ratio is the editor's overhead (copy, thread hop, upload, paint). Runs under Xvfb
with the GL viewport when Xvfb is installed, else offscreen with the raster viewer.

    python benchmarks/bench_gui.py [--graph G.json --param NODE.PARAM --values 0.5,1.5]

By default the drag moves the parameter panel's SCurve `sigma` slider (the real widget, so the
panel, the undo merge and the evaluator are all in the path) in the first graph in graphs/ with an
SCurve, its RenderToFBO nodes set to `--render-size` (1024) squared; else Constant `intensity` on a
512x512 image.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def start_display() -> subprocess.Popen | None:
    if os.environ.get("DISPLAY") or not shutil.which("Xvfb"):
        os.environ.setdefault("QT_QPA_PLATFORM", "xcb" if os.environ.get("DISPLAY") else "offscreen")
        return None
    n = next(i for i in range(150, 200) if not Path(f"/tmp/.X11-unix/X{i}").exists())
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.perf_counter()
    while not Path(f"/tmp/.X11-unix/X{n}").exists() and time.perf_counter() - t0 < 10:
        time.sleep(0.05)
    os.environ["DISPLAY"] = f":{n}"
    os.environ["QT_QPA_PLATFORM"] = "xcb"
    return proc


def big_graph(path: Path, n: int = 200) -> Path:
    """n nodes: chains of image->image nodes hanging off Constants (generic over the catalogue)."""
    from nodeibl import registry

    filters = [name for name, cls in registry.catalogue().items()
               if cls.cacheable and [p.type for p in cls.inputs if not p.optional] == ["image"]
               and cls.outputs and cls.outputs[0].type == "image" and not cls.uses_gl] or ["Save"]
    nodes, edges = [], []
    chain = 4
    for i in range(n // chain):
        src = f"c{i}"
        nodes.append({"id": src, "type": "Constant", "params": {"intensity": 1.0 + i % 7}})
        for j in range(chain - 1):
            t = filters[(i + j) % len(filters)]
            nid = f"n{i}_{j}"
            params = {"path": f"out/{nid}.png"} if t == "Save" else {}
            nodes.append({"id": nid, "type": t, "params": params})
            port = registry.get(t).inputs[0].name
            edges.append({"from": f"{src}.image", "to": f"{nid}.{port}"})
            src = nid
    path.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "nodes": nodes, "edges": edges,
                                "output": "c0"}))
    return path


def drag_target(tmp: Path, args: argparse.Namespace) -> tuple[Path, str, str, list[float]]:
    if args.graph:
        nid, param = args.param.rsplit(".", 1)
        return Path(args.graph), nid, param, [float(v) for v in args.values.split(",")]
    for g in sorted((REPO / "graphs").glob("*.json")):
        try:
            doc = json.loads(g.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        for nd in doc.get("nodes", []):
            if nd.get("type") == "SCurve":
                return g, nd["id"], "sigma", [0.2 + 0.05 * i for i in range(20)]
    path = tmp / "flat.json"
    path.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "output": "c", "edges": [],
                                "nodes": [{"id": "c", "type": "Constant",
                                           "params": {"width": 512, "height": 512}}]}))
    return path, "c", "intensity", [1.0 + 0.1 * i for i in range(20)]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--graph")
    ap.add_argument("--param", default="")
    ap.add_argument("--values", default="")
    ap.add_argument("--render-size", type=int, default=1024)
    ap.add_argument("--skip-8k", action="store_true", help="leave out the 8192x4096 probe case")
    ap.add_argument("--only-8k", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    xvfb = start_display()
    try:
        rc = run_8k() if args.only_8k else run(args)
    finally:
        sys.stdout.flush()
        if xvfb is not None:
            xvfb.terminate()
    os._exit(rc)  # skip Qt's teardown: the X server it would talk to is gone


def run(args: argparse.Namespace) -> int:
    from nodeibl.graph import Graph
    from nodeibl.ui.app import application, wait_until_shown

    tmp = Path(tempfile.mkdtemp(prefix="bench_gui_"))
    os.environ["NODEIBL_APP_DIR"] = str(tmp / "app")
    app = application()
    from nodeibl.ui.mainwindow import MainWindow

    rows = []
    # 1. open a 200-node graph: load + validate + build the scene + first paint (evaluation excluded)
    big = big_graph(tmp / "big.json")
    win = MainWindow(interactive=False)
    win.show()
    app.processEvents()
    t0 = time.perf_counter()
    win.open_path(big, offer_recovery=False)
    app.processEvents()
    win.view.viewport().repaint()
    t_open = time.perf_counter() - t0
    t_load = min(_timed(lambda: Graph.load(big)) for _ in range(3))
    rows.append(("open 200-node graph", f"{t_open * 1000:.0f} ms", f"{t_load * 1000:.0f} ms (Graph.load)",
                 f"{t_open / t_load:.1f}x", "< 1000 ms", "ok" if t_open < 1.0 else "MISS"))
    wait_until_shown(app, win, 120)
    win.evaluator.shutdown()
    win.close()

    # 2. parameter change -> viewport shows the new result
    graph_path, nid, param, values = drag_target(tmp, args)
    graph = Graph.load(graph_path)
    sized = [n for n, node in graph.nodes.items() if node.type == "RenderToFBO"]
    for n in sized:
        graph.set_param(n, "width", args.render_size)
        graph.set_param(n, "height", args.render_size)
    size = f", {args.render_size}² render" if sized else ""
    rows += measure_drag(app, graph, graph_path, nid, param, values, size, 100.0, bool(args.graph))
    # 3. an 8K probe: HDRLoad -> SCurve on the lat-long image, viewed (issue 10: <= 150 ms, memory <= 3x),
    # in a fresh process: its memory is measured from a clean start
    if not args.skip_8k:
        got = subprocess.run([sys.executable, __file__, "--only-8k"], capture_output=True, text=True)
        line = [ln for ln in got.stdout.splitlines() if ln.startswith("ROWS ")]
        if not line:
            raise SystemExit(f"the 8K case failed:\n{got.stdout[-2000:]}\n{got.stderr[-2000:]}")
        print(got.stdout.replace(line[0], "").strip())
        rows += [tuple(r) for r in json.loads(line[0][5:])]
    _table(["measure", "ours", "baseline", "ratio", "goal", ""], rows)
    return 0


def run_8k() -> int:
    """The 8K case alone (a child process of `run`): prints its rows as JSON."""
    from nodeibl.graph import Graph
    from nodeibl.ui.app import application

    tmp = Path(tempfile.mkdtemp(prefix="bench_gui8k_"))
    os.environ["NODEIBL_APP_DIR"] = str(tmp / "app")
    app = application()
    probe = make_probe(tmp, 8192)
    g8 = Graph(tmp)
    g8.add_node("HDRLoad", "load", {"path": str(probe)})
    g8.add_node("SCurve", "tone", {"sigma": 0.5})
    g8.connect("load", "image", "tone", "image")
    g8.output = "tone"
    rows = measure_stages(app, g8, tmp / "probe8k.json", "tone", "sigma", [0.3 + 0.1 * i for i in range(5)],
                          decoded=8192 * 4096 * 3 * 4)
    print("ROWS " + json.dumps(rows))
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


def make_probe(folder: Path, width: int) -> Path:
    """A synthetic width x width/2 half EXR: a bundled probe resized with OpenImageIO (in a child
    process, so its buffers do not count in this one's memory)."""
    path = folder / f"probe_{width}.exr"
    code = ("import sys, OpenImageIO as oiio\n"
            "src = oiio.ImageBuf(sys.argv[1]); w = int(sys.argv[3])\n"
            "big = oiio.ImageBufAlgo.resize(src, roi=oiio.ROI(0, w, 0, w // 2, 0, 1, 0, 3))\n"
            "big.set_write_format(oiio.HALF)\n"
            "sys.exit(0 if big.write(sys.argv[2]) else big.geterror())\n")
    subprocess.run([sys.executable, "-c", code, str(REPO / "graphs" / "probes" / "uffizi.hdr"), str(path),
                    str(width)], check=True)
    return path


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


class PeakRss:
    """Samples this process's resident set every 5 ms in a thread (the GIL is released in sleep)."""

    def __init__(self) -> None:
        import threading

        self.base = _rss()
        self.peak = self.base
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()

    def _loop(self) -> None:
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, _rss())

    def stop(self) -> int:
        self._stop.set()
        self._t.join()
        return self.peak


def measure_drag(app, graph, graph_path: Path, nid: str, param: str, values: list[float], size: str,
                 goal_ms: float, view_it: bool, decoded: int | None = None) -> list[tuple]:
    """Drag `nid.param` over `values` (proxy and full resolution, both directions) in a fresh window;
    rows: latency to the viewport vs the engine alone, and with `decoded` the peak memory."""
    from nodeibl.scheduler import Engine
    from nodeibl.ui import commands
    from nodeibl.ui.app import wait_until_shown
    from nodeibl.ui.mainwindow import MainWindow

    rows = []
    rss0 = _rss()
    peak = PeakRss() if decoded else None
    win = MainWindow(interactive=False)
    win.show()
    win.load_graph(graph, graph_path)
    win.set_view(nid if nid in win.doc.graph.nodes and view_it else None)
    wait_until_shown(app, win, 300)
    win.scene.select_nodes([nid])
    app.processEvents()
    editor = win.params.editors.get(param)
    slider = getattr(editor, "slider", None)
    painted: list[float] = []
    win.viewport.framePainted.connect(lambda: painted.append(time.perf_counter()))
    shown: list[float] = []
    win.viewport.shown.connect(lambda: shown.append(time.perf_counter()))

    from PySide6.QtCore import QEventLoop, QTimer

    def idle(seconds: float) -> None:
        loop = QEventLoop()
        QTimer.singleShot(max(1, round(seconds * 1000)), loop.quit)
        win.viewport.framePainted.connect(loop.quit)
        win.viewport.shown.connect(loop.quit)
        loop.exec()
        win.viewport.framePainted.disconnect(loop.quit)
        win.viewport.shown.disconnect(loop.quit)

    def drag(proxy: bool, moves: list[float]) -> list[float]:
        """One slider drag over `moves`: each move's time until the viewport painted its result."""
        win.use_proxy = proxy
        if peak is not None:
            peak.peak = _rss()
        out = []
        if slider is not None:
            slider.setSliderDown(True)  # one drag: every move merges into one undo step
        for v in moves:
            if slider is not None and slider.value() == editor._to_slider(v):
                continue  # no move, no update
            n_shown, n_painted = len(shown), len(painted)
            t0 = time.perf_counter()
            if slider is not None:
                slider.setValue(editor._to_slider(v))
            else:
                win.doc.undo.push(commands.SetParams(win.doc, nid, {param: v}, ("bench", 1)))
            while len(shown) == n_shown or (win.viewport.gl and len(painted) == n_painted):
                idle(0.002)  # sleep in the event loop as the app does (a busy processEvents loop
                if time.perf_counter() - t0 > 60:  # would starve the worker thread of the GIL)
                    raise SystemExit("no viewport update within 60 s")
            out.append((painted[-1] if win.viewport.gl else shown[-1]) - t0)
            idle(0.03)  # the mouse moves on ~30 ms later
        if slider is not None:
            slider.setSliderDown(False)
        wait_until_shown(app, win, 300)
        if peak is not None:
            peaks[proxy] = max(peaks.get(proxy, 0), peak.peak)
        return out

    peaks: dict[bool, int] = {}
    back = list(reversed(values))
    full, off = [], []
    latencies = []
    for moves in (values, back):  # interleaved: ours, the drag proxy, and display resolution off (before)
        full += drag(False, moves)
        latencies += drag(True, moves)
        win.display_res = False
        off += drag(False, list(reversed(moves)))
        win.display_res = True
    steps = win.doc.undo.count()
    # baseline: the engine alone re-evaluating the viewed node after the same change
    g = win.doc.graph.copy()
    view = win.viewed_node()
    where = win.viewport.describe().split(",")[0]
    if peak is not None:
        peak.stop()  # the window's drags only, not the baseline below
    win.evaluator.shutdown()
    win.close()
    engine = Engine()
    engine.evaluate(g, [view])
    base = []
    for v in back[:6]:
        g.set_param(nid, param, v)
        base.append(_timed(lambda e=engine: e.evaluate(g, [view])))
    base_med = statistics.median(base)
    how = "slider drag" if slider is not None else "change"
    off_med = statistics.median(off)
    off_p90 = sorted(off)[int(0.9 * (len(off) - 1))]
    for label, lat in (("drag-time proxy", latencies), ("full resolution", full)):
        med = statistics.median(lat)
        p90 = sorted(lat)[int(0.9 * (len(lat) - 1))]
        rows.append((f"{nid}.{param} {how} -> viewport, {label} ({where}{size})",
                     f"{med * 1000:.1f} ms (p90 {p90 * 1000:.1f})", f"{base_med * 1000:.1f} ms (engine, full)",
                     f"{med / base_med:.2f}x", f"p90 <= {goal_ms:.0f} ms", "ok" if p90 * 1000 <= goal_ms else "MISS"))
    rows.append((f"{nid}.{param} full resolution, display resolution off (before; same window, interleaved)",
                 f"{off_med * 1000:.1f} ms (p90 {off_p90 * 1000:.1f})",
                 f"{statistics.median(full) * 1000:.1f} ms (ours, full resolution)",
                 f"{statistics.median(full) / off_med:.2f}x (ours / before)", "", ""))
    if peak is not None:
        for proxy, label in ((True, "drag-time proxy"), (False, "full resolution")):
            top = peaks.get(proxy, rss0)
            rows.append((f"peak memory, {label} drags (over the {rss0 / 2**20:.0f} MiB before the window)",
                         f"{(top - rss0) / 2**20:.0f} MiB", f"{decoded / 2**20:.0f} MiB (decoded float32 image)",
                         f"{(top - rss0) / decoded:.2f}x", "<= 3x", "ok" if top - rss0 <= 3 * decoded else "MISS"))
    print(f"{nid}.{param}{size}: 6 drags of {len(values)} slider moves made {steps} undo step(s)")
    return rows


class Stages:
    """One window's 8K session, stage by stage: each stage's latencies to the viewport and the peak
    memory while it ran (over the RSS before the window was made)."""

    def __init__(self, app, win, peak: PeakRss, rss0: int) -> None:
        from PySide6.QtCore import QEventLoop, QTimer

        self.app, self.win, self.peak, self.rss0 = app, win, peak, rss0
        self.painted: list[float] = []
        win.viewport.framePainted.connect(lambda: self.painted.append(time.perf_counter()))
        self._loop_t = (QEventLoop, QTimer)
        self.latency: dict[str, list[float]] = {}
        self.peaks: dict[str, int] = {}
        self.shown: dict[str, str] = {}  # stage -> the viewer's resolution label when it ended

    def idle(self, seconds: float) -> None:
        QEventLoop, QTimer = self._loop_t
        loop = QEventLoop()
        QTimer.singleShot(max(1, round(seconds * 1000)), loop.quit)
        self.win.viewport.framePainted.connect(loop.quit)
        loop.exec()
        self.win.viewport.framePainted.disconnect(loop.quit)

    def until(self, done, t0: float, what: str) -> float:
        """Seconds from t0 until `done()` holds and a frame was painted since t0 (GL), the last one."""
        n = len(self.painted)
        while not done() or (self.win.viewport.gl and len(self.painted) == n):
            self.idle(0.002)  # sleep in the event loop as the app does
            if time.perf_counter() - t0 > 120:
                raise SystemExit(f"{what}: no viewport update within 120 s")
        return (self.painted[-1] if self.win.viewport.gl else time.perf_counter()) - t0

    def begin(self, stage: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {stage}", file=sys.stderr, flush=True)
        self.peak.peak = _rss()
        self.latency.setdefault(stage, [])

    def end(self, stage: str) -> None:
        from nodeibl.ui.app import wait_until_shown

        wait_until_shown(self.app, self.win, 300)
        self.peaks[stage] = max(self.peaks.get(stage, 0), self.peak.peak)
        self.shown[stage] = self.win.viewport.resolution_label().split("(")[0].strip(" ·") or "full resolution"


def measure_stages(app, graph, graph_path: Path, nid: str, param: str, values: list[float],
                   decoded: int) -> list[tuple]:
    """The 8K probe stage by stage in one window: open; slider drags at proxy resolution; release
    (the display-resolution result); slider drags evaluated at display resolution; zoom to 1:1 (full
    resolution) and moves there; zoom back out. Then, in the same window, today's behaviour before
    display resolution (every release at full resolution) and the engine alone, as baselines."""
    from PySide6.QtCore import QPointF

    from nodeibl.scheduler import Engine
    from nodeibl.ui.app import wait_until_shown
    from nodeibl.ui.mainwindow import MainWindow

    rss0 = _rss()
    peak = PeakRss()
    t0 = time.perf_counter()
    win = MainWindow(interactive=False)
    win.show()
    win.load_graph(graph, graph_path)
    win.set_view(nid)
    st = Stages(app, win, peak, rss0)
    st.begin("open")
    wait_until_shown(app, win, 300)
    st.latency["open"] = [time.perf_counter() - t0]
    st.end("open")
    win.scene.select_nodes([nid])
    app.processEvents()
    editor = win.params.editors[param]
    slider = editor.slider
    vp, canvas = win.viewport, win.viewport.canvas

    import weakref

    evaluate = win.evaluator._evaluate
    watched: list = []  # the viewer's full-size pixels before a move at 1:1 (a weakref), if any
    held: dict[str, list[bool]] = {}  # stage -> per full job of the viewed node: was the old one alive?

    def spy(job, targets, token):
        if watched and nid in targets and job.view == nid:
            held.setdefault(watched[1], []).append(watched[0]() is not None)
            watched.clear()
        return evaluate(job, targets, token)

    win.evaluator._evaluate = spy

    def move(v: float, done, stage: str) -> None:
        watched.clear()
        if vp.value is not None and vp.proxy == 1 and vp.value.width * vp.value.height > 4 * 1024 * 1024:
            watched.extend([weakref.ref(vp.value.pixels), stage])
        t = time.perf_counter()
        slider.setValue(editor._to_slider(v))
        st.latency[stage].append(st.until(done, t, stage))
        st.idle(0.03)  # the mouse moves on ~30 ms later

    def drag(stage: str, proxy: bool, moves: list[float], full: bool = False) -> None:
        win.use_proxy = proxy
        st.begin(stage)
        slider.setSliderDown(True)
        for v in moves:
            if slider.value() == editor._to_slider(v):
                continue
            g0 = win.generation
            move(v, lambda g0=g0: win.shown_generation > g0 and (vp.proxy == 1) == full, stage)
        slider.setSliderDown(False)
        st.end(stage)

    def release_drags(stage: str, moves: list[float]) -> None:
        """A short drag per value (one proxy move), timed from the release to the painted result."""
        win.use_proxy = True
        st.begin(stage)
        for v in moves:
            if slider.value() == editor._to_slider(v):
                continue
            slider.setSliderDown(True)
            g0 = win.generation
            slider.setValue(editor._to_slider(v))
            st.until(lambda g0=g0: win.shown_generation > g0, time.perf_counter(), "proxy move")
            t = time.perf_counter()
            slider.setSliderDown(False)
            g1 = win.generation
            st.latency[stage].append(st.until(lambda g1=g1: win.shown_generation >= g1 and not
                                              (vp.proxy > 1 and not vp.display), t, stage))
            wait_until_shown(app, win, 300)
        st.end(stage)

    def zoom_to(scale: float, stage: str, full: bool) -> None:
        st.begin(stage)
        t = time.perf_counter()
        centre = QPointF(canvas.width() / 2, canvas.height() / 2)
        canvas.zoom_at(centre, scale / canvas.params.scale)
        st.latency[stage].append(st.until(lambda: (vp.proxy == 1) == full and not win._zoom_timer.isActive()
                                          and win.evaluator.idle(), t, stage))
        st.end(stage)

    back = list(reversed(values))
    drag("drag-time proxy", True, values)
    drag("drag-time proxy", True, back)
    release_drags("release -> display resolution", [v + 0.05 for v in values])
    drag("drags at display resolution", False, values)
    fit_scale = canvas.params.scale
    zoom_to(1.0, "zoom to 1:1 -> full resolution", True)
    drag("moves at 1:1 (full resolution)", False, back[1:], full=True)
    zoom_to(fit_scale, "zoom back out -> display resolution", False)
    stage_order = list(st.latency)
    # baselines in the same window: today's behaviour (every result at full resolution, fitted)
    win.display_res = False
    win.request_evaluation()
    wait_until_shown(app, win, 300)
    drag("baseline: full resolution (display resolution off)", False, values, full=True)
    peak.stop()
    g = win.doc.graph.copy()
    where = vp.describe().split(",")[0]
    win.evaluator.shutdown()
    win.close()
    engine = Engine()
    engine.evaluate(g, [nid])
    base = []
    for v in back:
        g.set_param(nid, param, v)
        base.append(_timed(lambda e=engine: e.evaluate(g, [nid])))
    base_med = statistics.median(base)
    full_lat = st.latency["baseline: full resolution (display resolution off)"]
    full_med = statistics.median(full_lat)
    rows = []
    for stage in stage_order:
        lat = st.latency[stage]
        med = statistics.median(lat)
        p90 = sorted(lat)[max(0, math.ceil(0.9 * len(lat)) - 1)]  # nearest rank: the worst of a few
        mem = st.peaks[stage] - rss0
        fast = stage.startswith(("drag", "release"))  # the goal's stages; the zooms wait ZOOM_SETTLE_MS first
        old = (f"; old full result alive as the new full job started: {sum(held[stage])} of {len(held[stage])}"
               if stage in held else "")
        rows.append((f"8K {stage} ({where}; {st.shown[stage]}, n={len(lat)}{old})",
                     f"{med * 1000:.0f} ms (p90 {p90 * 1000:.0f}); peak {mem / 2**20:.0f} MiB = {mem / decoded:.2f}x",
                     f"{full_med * 1000:.0f} ms (full res. before) / {base_med * 1000:.0f} ms (engine, full)",
                     f"{med / full_med:.3f}x", "p90 <= 150 ms, <= 3x" if fast else "<= 3x",
                     "ok" if (p90 * 1000 <= 150 or not fast) and mem <= 3 * decoded else "MISS"))
    mem = st.peaks["baseline: full resolution (display resolution off)"] - rss0
    b = held.get("baseline: full resolution (display resolution off)", [])
    rows.append((f"8K baseline: full resolution a move (display resolution off, n={len(full_lat)}; old full "
                 f"result alive as the new full job started: {sum(b)} of {len(b)})",
                 f"{full_med * 1000:.0f} ms; peak {mem / 2**20:.0f} MiB = {mem / decoded:.2f}x",
                 f"{base_med * 1000:.0f} ms (engine, full)", f"{full_med / base_med:.2f}x", "", ""))
    print(f"{nid}.{param}, 8192x4096 probe: {win.doc.undo.count()} undo step(s); decoded image "
          f"{decoded / 2**20:.0f} MiB; RSS before the window {rss0 / 2**20:.0f} MiB")
    return rows


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _table(head: list[str], rows: list[tuple]) -> None:
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    for j, r in enumerate([head, *rows]):
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))
        if j == 0:
            print("  ".join("-" * w for w in widths))


if __name__ == "__main__":
    sys.exit(main())
