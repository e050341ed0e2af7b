"""Server side of the editor's release-to-view latency (issue 18, item 11), against a full resend.

For the three edits the issue names -- a 15-step sculpt drag on the 1,000-branch tree (Deformation
grammars page), a paste into a 10,000-element world (Worldbrush) and a control-point move
(Waterfalls) -- this times, on the editor's own session (no browser), what happens between the
pointer release and the last scene update leaving the server: the handler of the drag's ``end``
event. The baseline is the same handler with every scene node sent again (the editor before issue
18: no scene cache) and, for the grammar drag, the coherency checks run before the view.

It also counts what leaves the server for each edit: scene messages and their bytes (viser's
msgpack payload plus the raw binary buffers that follow it on the websocket), recorded where viser
queues them.

The browser's share (receiving, parsing, drawing under SwiftShader) is measured by
``tests/editor/test_issue18.py::test_item11_release_to_view_latency``.

    PYTHONPATH=src python bench/editor_latency.py [--reps 5]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from smartshapes.editor.adapter import DragEvent
from smartshapes.editor.app import EditorApp

_QUEUED: list = []  # (messages, bytes) of the edit being measured


def _record_messages() -> None:
    """Count every message viser queues (any scope), with its wire size."""
    import msgspec
    import viser.infra._infra as infra

    original = infra.WebsockMessageHandler.queue_message

    def queue_message(self, message):  # noqa: ANN001
        buffers: list = []
        payload = msgspec.msgpack.encode(message.as_serializable_dict(buffers))
        _QUEUED.append((type(message).__name__, len(payload) + sum(b.nbytes for b in buffers)))
        return original(self, message)

    infra.WebsockMessageHandler.queue_message = queue_message


_NOT_NODES = {"NotificationShowMessage", "NotificationUpdateMessage", "RunJavascriptMessage"}


def _ms(fn, reps: int) -> list[float]:
    out = []
    for k in range(reps):
        t0 = time.perf_counter()
        fn(k)
        out.append(1e3 * (time.perf_counter() - t0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    _record_messages()
    app = EditorApp(port=0, root="/")
    app.start()
    ui = app.ui
    rows = []
    sizes: dict = {}
    try:
        # --- grammars: the 1,000-branch tree, a 15-step sculpt drag ---------------------------
        from smartshapes.grammars.tools import new_object

        g = ui.call(app.activate, "grammars", timeout=600)
        ui.call(g.document.replace, new_object("tree", seed=0, size=1000), timeout=600)
        trunk = [e for e in g.document.state.preorder() if e.type == "branch"][0]
        at = 0.5 * (np.asarray(trunk.params["start"]) + np.asarray(trunk.params["end"]))

        def drag(k: int, *, baseline: bool) -> float:
            sign = 1 if k % 2 == 0 else -1
            P = [at + [sign * 0.02 * i, 0, 0] for i in range(16)]
            ev = lambda ph, p: DragEvent(1, ph, "/grammars/object/bark", P[0], p, (0.5, 0.5), (0.5, 0.5))  # noqa: E731
            ui.call(g._on_drag, ev("start", P[0]))
            for p in P[1:-1]:
                if baseline:
                    ui.call(ui._sent.clear)
                ui.call(g._on_drag, ev("update", p))
            if baseline:
                ui.call(ui._sent.clear)
            _QUEUED.clear()
            t0 = time.perf_counter()
            if baseline:  # the old end: checks before the view is answered
                ui.call(g._on_drag, ev("update", P[-1]))
                ui.call(g.check)
            else:
                ui.call(g._on_drag, ev("update", P[-1]))
            ui.call(g._on_drag, ev("end", P[-1]))
            t = time.perf_counter() - t0
            ui.wait_idle(600)
            sizes[("tree 1,000 branches: last update + release", baseline)] = list(_QUEUED)
            return 1e3 * t

        for baseline in (True, False):
            ts = [drag(k, baseline=baseline) for k in range(args.reps)]
            rows.append(("tree 1,000 branches: last update + release", baseline, ts))

        # --- worldbrush: a paste into a 10k-element world ---------------------------------------
        from smartshapes.editor.pages.worldbrush import WorldbrushState
        from smartshapes.worldbrush import paste, rect_zone

        wb = ui.call(app.activate, "worldbrush", timeout=600)
        st = wb.state
        big, _ = paste(st.world.with_extent((0, 1100, 0, 1000)), st.palette.get("forest"), rect_zone(0, 0, 1100, 1000), rng=np.random.default_rng(1))
        ui.call(wb.document.replace, WorldbrushState(big, st.palette), timeout=600)
        wb.tool.value = "paste"
        wb.color.value = "village"
        n_world = len(wb.state.world)

        def paste_ms(k: int, *, baseline: bool) -> float:
            c = 250.0 + 300.0 * (k % 3)
            if baseline:
                ui.call(ui._sent.clear)
            _QUEUED.clear()
            t0 = time.perf_counter()
            ui.call(wb.apply_tool, "paste", (c, 300.0), (c + 250.0, 650.0), timeout=600)
            t = time.perf_counter() - t0
            sizes[(f"paste into a {n_world}-element world", baseline)] = list(_QUEUED)
            ui.call(app.undo)
            return 1e3 * t

        for baseline in (True, False):
            ts = [paste_ms(k, baseline=baseline) for k in range(args.reps)]
            rows.append((f"paste into a {n_world}-element world", baseline, ts))

        # --- waterfalls: a control-point move ----------------------------------------------------
        wf = ui.call(app.activate, "waterfalls", timeout=600)
        ui.call(wf.example, timeout=600)
        pid = next(iter(wf.document.state.controllers.values())).points[1]
        xy0 = wf.document.state.points[pid].xy.copy()

        def move_ms(k: int, *, baseline: bool) -> float:
            to = xy0 + [2.5 * wf.terrain.cell * (1 if k % 2 == 0 else -1), 0.0]
            if baseline:
                ui.call(ui._sent.clear)
            _QUEUED.clear()
            t0 = time.perf_counter()
            ui.call(wf.move, pid, to, timeout=600)
            t = time.perf_counter() - t0
            sizes[("waterfall point move", baseline)] = list(_QUEUED)
            return 1e3 * t

        for baseline in (True, False):
            ts = [move_ms(k, baseline=baseline) for k in range(args.reps)]
            rows.append(("waterfall point move", baseline, ts))
    finally:
        app.stop()
    print(f"load average {os.getloadavg()[0]:.1f}, {args.reps} repetitions; server-side ms from the release to the last scene update sent")
    print(f"{'edit':48s} {'full resend':>12s} {'incremental':>12s} {'ratio':>6s}")
    by = {}
    for name, baseline, ts in rows:
        by.setdefault(name, {})[baseline] = float(np.median(ts))
    for name, d in by.items():
        print(f"{name:48s} {d[True]:12.0f} {d[False]:12.0f} {d[True] / d[False]:6.1f}x")
    print("\nwhat leaves the server (last repetition): messages, scene nodes created, MB")
    print(f"{'edit':48s} {'full resend':>24s} {'incremental':>24s}")
    for name in by:
        cells = []
        for baseline in (True, False):
            q = sizes.get((name, baseline), [])
            created = sum(
                1 for k, _ in q if k.endswith("Message") and k not in _NOT_NODES and not k.startswith(("Set", "Gui", "Remove", "SceneNodeUpdate"))
            )
            cells.append(f"{len(q):4d} msg {created:3d} new {sum(b for _, b in q) / 1e6:6.2f} MB")
        print(f"{name:48s} {cells[0]:>24s} {cells[1]:>24s}")


if __name__ == "__main__":
    main()
