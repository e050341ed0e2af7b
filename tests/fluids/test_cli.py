"""``smartshapes fluids`` verbs: features, copy, cut, paste, render, temporality, example; errors exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from smartshapes.cli import main
from smartshapes.core.sequence import MeshSequence


@pytest.fixture(autouse=True)
def _quiet(monkeypatch):
    monkeypatch.setenv("SMARTSHAPES_NO_PROGRESS", "1")


def test_features_copy_paste_cut_render_round_trip(tmp_path, capsys):
    src = tmp_path / "bumps"
    assert main(["fluids", "example", "bumps", "--frames", "12", "-o", str(src)]) == 0  # bumps A (0..11) and B (5..11)
    assert main(["fluids", "features", str(src), "--workers", "1", "-o", str(tmp_path / "f.json")]) == 0
    d = json.loads((tmp_path / "f.json").read_text())
    assert [(f["first_frame"], f["last_frame"]) for f in d["features"]] == [(0, 11), (5, 11)] and d["detection"]["beta"] == 10
    assert main(["fluids", "copy", str(src), "--workers", "1", "--pick=0.6,0.06,0.3", "--frame", "5", "-o", str(tmp_path / "b.stf")]) == 0
    assert "feature 1 (frames 5..11" in capsys.readouterr().out
    assert (
        main(
            [
                "fluids",
                "paste",
                str(src),
                str(tmp_path / "b.stf"),
                "--at",
                "0,0,0",
                "--frame",
                "2",
                "--time-scale",
                "2",
                "--fade-in",
                "2",
                "--scale",
                "0.5",
                "-o",
                str(tmp_path / "pasted"),
            ]
        )
        == 0
    )
    out, seq = MeshSequence(tmp_path / "pasted"), MeshSequence(src)
    assert out.frame_numbers == seq.frame_numbers and out.format == seq.format
    # a refined frame appends vertices after the target's own, which keep their order
    lift = [float(np.abs(out[t].vertices[: len(seq[t].vertices)] - seq[t].vertices).max()) for t in range(12)]
    assert lift[0] == lift[1] == lift[2] == 0.0 and lift[4] > 0.02  # faded in from frame 2 (weight 0 there)
    assert main(["fluids", "cut", str(src), "--workers", "1", "--feature", "0", "-o", str(tmp_path / "cut")]) == 0
    cut = MeshSequence(tmp_path / "cut")
    a = seq[3].vertices
    near_a = np.hypot(a[:, 0] - (-0.6 + 3 * 0.03), a[:, 2] + 0.5) < 0.05
    assert cut[3].vertices[near_a, 1].max() < a[near_a, 1].max() - 0.02  # bump A's crest is gone
    assert (
        main(
            [
                "fluids",
                "render",
                str(src),
                "--features",
                str(tmp_path / "f.json"),
                "--frames",
                "0:12:4",
                "--size",
                "96x72",
                "-o",
                str(tmp_path / "r.png"),
            ]
        )
        == 0
    )
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "r.png"))
    assert img.shape[1] > 2 * 96 and (img != img[0, 0]).any()


def test_temporality_verb_prints_json(tmp_path, capsys):
    main(["fluids", "example", "periodic", "-o", str(tmp_path / "loop")])
    capsys.readouterr()
    assert main(["fluids", "temporality", str(tmp_path / "loop"), "--workers", "1", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["temporality"] == "periodic" and r["period"] == 12


@pytest.mark.parametrize(
    "argv, match",
    [
        (["fluids", "features", "{missing}", "-o", "{tmp}/f.json"], "does not exist"),
        (["fluids", "features", "{bumps}", "--beta", "-1", "-o", "{tmp}/f.json"], "beta"),
        (["fluids", "copy", "{bumps}", "--feature", "99", "--workers", "1", "-o", "{tmp}/x.stf"], "no space-time feature 99"),
        (["fluids", "copy", "{bumps}", "--workers", "1", "-o", "{tmp}/x.stf"], "--feature ID[,ID...], or with --pick"),
        (["fluids", "paste", "{bumps}", "{tmp}/bad.stf", "--at", "0,0", "--frame", "0", "-o", "{tmp}/p"], "three numbers"),
        (["fluids", "paste", "{bumps}", "{tmp}/bad.stf", "--at", "0,0,0", "--frame", "0", "-o", "{tmp}/p"], "magic"),
        (["fluids", "cut", "{bumps}", "--feature", "0", "--workers", "1", "-o", "{bumps}"], "never modified"),
        (["fluids", "render", "{bumps}", "--frames", "50:60", "-o", "{tmp}/r.png"], "selects no frame"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(bumps, tmp_path, capsys, argv, match):
    (tmp_path / "bad.stf").write_bytes(b"not a feature")
    subst = {"{missing}": str(tmp_path / "nope"), "{tmp}": str(tmp_path), "{bumps}": str(bumps[0])}
    args = [a for a in argv]
    for k, v in subst.items():
        args = [a.replace(k, v) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]


def test_a_broken_frame_gives_no_traceback_from_the_real_command(tmp_path):
    seq = tmp_path / "seq"
    seq.mkdir()
    for k in range(3):
        (seq / f"f_{k}.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (seq / "f_1.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    r = subprocess.run(
        [sys.executable, "-m", "smartshapes", "-q", "fluids", "features", str(seq), "--workers", "1", "-o", str(tmp_path / "f.json")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "f_1.obj" in r.stderr


def test_groups_paths_paint_and_the_thesis_threshold_from_the_cli(tmp_path, capsys):
    from smartshapes.core.io import describe
    from smartshapes.fluids.fileformat import load_feature
    from smartshapes.fluids.groups import FeatureGroup

    src = tmp_path / "bumps"
    assert main(["fluids", "example", "bumps", "--frames", "12", "-o", str(src)]) == 0  # bumps A (0..11) and B (5..11)
    # a feature group: both bumps in one .stf
    assert main(["fluids", "copy", str(src), "--workers", "1", "--feature", "0,1", "-o", str(tmp_path / "g.stf")]) == 0
    assert "group of 2 features 0,1 (frames 0..11" in capsys.readouterr().out
    g = load_feature(tmp_path / "g.stf")
    assert isinstance(g, FeatureGroup) and g.feature_ids == [0, 1] and describe(tmp_path / "g.stf")["features"] == [0, 1]
    # the same group picked by clicks
    assert (
        main(
            [
                "fluids",
                "copy",
                str(src),
                "--workers",
                "1",
                "--pick=0.6,0.06,0.3",
                "--pick=-0.45,0.06,-0.5",
                "--frame",
                "5",
                "-o",
                str(tmp_path / "g2.stf"),
            ]
        )
        == 0
    )
    assert load_feature(tmp_path / "g2.stf").feature_ids == [1, 0]
    # paste it with a trajectory key lifting bump B by 0.1 at target frame 8 (held to the end, ramped from frame 5)
    base = ["fluids", "paste", str(src), str(tmp_path / "g.stf"), "--at=-0.5,0,-0.4", "--frame", "0", "--keep-orientation", "--no-refine"]
    assert main(base + ["-o", str(tmp_path / "p0")]) == 0
    assert main(base + ["--path", "0,0,0@5", "--path", "0,0.1,0@8", "--path-relative", "--path-features", "1", "-o", str(tmp_path / "p1")]) == 0
    assert "trajectory through 2 key(s)" in capsys.readouterr().out.splitlines()[-1]
    p0, p1 = MeshSequence(tmp_path / "p0"), MeshSequence(tmp_path / "p1")
    lift = [float(p1[t].vertices[:, 1].max() - p0[t].vertices[:, 1].max()) for t in range(12)]
    assert max(abs(x) for x in lift[:6]) < 1e-6 and lift[8] > 0.05 and lift[11] > 0.05
    # paint: a stroke on the flat water far from both bumps adds a frame feature there; one on bump A removes it
    assert main(["fluids", "features", str(src), "--workers", "1", "-o", str(tmp_path / "f0.json")]) == 0
    assert (
        main(
            [
                "fluids",
                "features",
                str(src),
                "--workers",
                "1",
                "--paint-in=0.7,0,-0.7@3",
                "--brush",
                "0.08",
                "--paint-out=-0.51,0.08,-0.5@3",
                "-o",
                str(tmp_path / "f1.json"),
            ]
        )
        == 0
    )
    f0, f1 = (json.loads((tmp_path / n).read_text()) for n in ("f0.json", "f1.json"))
    at3 = lambda d: sorted(
        (round(fr["centroid"][0], 1), round(fr["centroid"][2], 1)) for f in d["features"] for fr in f["frames"] if fr["frame"] == 3
    )
    assert at3(f0) == [(-0.5, -0.5)] and at3(f1) == [(0.7, -0.7)]
    assert f1["paint"]["3"]["add"] and f1["paint"]["3"]["remove"]
    # the thesis's threshold, read literally
    assert main(["fluids", "features", str(src), "--workers", "1", "--thesis-threshold", "-o", str(tmp_path / "ft.json")]) == 0
    ft = json.loads((tmp_path / "ft.json").read_text())
    assert ft["aggregation"]["epsilon"] == pytest.approx(0.3 * ft["sequence"]["characteristic_length"])
    assert (
        main(
            ["fluids", "paste", str(src), str(tmp_path / "g.stf"), "--at", "0,0,0", "--frame", "0", "--path", "0,0,0@x", "-o", str(tmp_path / "bad")]
        )
        == 2
    )
    assert "X,Y,Z@T" in capsys.readouterr().err
