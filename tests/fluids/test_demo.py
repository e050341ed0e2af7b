"""The fluids section of ``smartshapes demo``: every step written, the bumps recovered, fades applied."""

from __future__ import annotations

import json

from smartshapes import demo


def test_the_fluids_demo_section_detects_copies_and_pastes(tmp_path):
    demo.run_demo(tmp_path, seed=0, progress=False, sections=["fluids"])
    summary = json.loads((tmp_path / "demo.json").read_text())
    (sec,) = summary["sections"]
    assert sec["status"] == "ok"
    figs = {it["title"]: it["figures"] for it in sec["items"]}
    first = figs["1. Space-time features of moving bumps"]
    assert first["space_time_features"] == first["bumps"] == 3 and first["worst_centroid_error_radius_fraction"] < 0.05
    paste = figs["4. Pasted into the ocean: time scale 1.5, scale 2, fades"]
    assert paste["fade_weights_first"][:3] == [0.0, 0.167, 0.333] and paste["max_pasted_displacement_m"] > 0.05
    for it in sec["items"]:
        assert (tmp_path / it["path"]).stat().st_size > 1000
    again = tmp_path / "again"
    demo.run_demo(again, seed=0, progress=False, sections=["fluids"])
    assert (again / "fluids" / "bump_features.json").read_bytes() == (tmp_path / "fluids" / "bump_features.json").read_bytes()
