"""The scene export: particles map and splash emitters beside the other maps."""

from __future__ import annotations

import json

import numpy as np

from smartshapes.waterfalls.export import write_outputs


def test_export_writes_the_particles_map_and_the_splash_emitters(valley_result, tmp_path):
    from PIL import Image

    out = write_outputs(valley_result, tmp_path / "out")
    img = np.asarray(Image.open(out / "maps" / "particles.png"))
    assert img.shape == valley_result.maps.particles.shape
    np.testing.assert_array_equal(img, np.round(np.clip(valley_result.maps.particles, 0, 1) * 255).astype(np.uint8))
    with np.load(out / "maps" / "maps.npz") as z:
        np.testing.assert_array_equal(z["particles"], valley_result.maps.particles)
    doc = json.loads((out / "splashes.json").read_text())
    assert doc["format"] == "smartshapes.waterfalls.splashes" and doc["version"] == 1
    e = valley_result.mesh.emitters
    assert [d["controller"] for d in doc["emitters"]] == e.controller == ["fall"]
    np.testing.assert_allclose(doc["emitters"][0]["position"], e.position[0])
    np.testing.assert_allclose(doc["emitters"][0]["rate"], e.rate[0])
    rep = json.loads((out / "report.json").read_text())
    assert rep["counts"]["splash_emitters"] == 1
