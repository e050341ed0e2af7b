"""The waterfalls demo section: every layer rendered, the build folder written, deterministic."""

from __future__ import annotations

from smartshapes.demo.waterfalls import waterfalls_section


def test_demo_section_writes_every_layer_and_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    items = waterfalls_section(a, 0)
    titles = [i.title for i in items]
    for layer in ("controllers", "graph", "types", "carved", "speed", "foam"):
        assert f"Layer: {layer}" in titles
        assert (a / f"{layer}.png").stat().st_size > 5000
    figs = items[0].figures
    assert figs["free_falls"] >= 1 and figs["pools"] >= 1 and figs["flow_conservation_m3s"] <= 1e-9
    waterfalls_section(b, 0)
    for rel in ("scene.json", "build/network.json", "build/report.json", "build/terrain.asc"):
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
