"""``smartshapes parts`` verbs: graph -> rules -> cuts -> swap -> check, vary, generate, and their errors."""

from __future__ import annotations

import json


from parts.helpers import model_path

from smartshapes.cli import main


def _run(capsys, *argv):
    code = main(["-q", "parts", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_graph_rules_cuts_swap_and_check_chain_on_the_ldraw_tractors(capsys, tmp_path):
    a, b = model_path("tractor"), model_path("eb")
    assert _run(capsys, "graph", a, "-o", tmp_path / "a.json")[0] == 0
    assert _run(capsys, "graph", b, "-o", tmp_path / "b.json")[0] == 0
    g = json.loads((tmp_path / "a.json").read_text())
    assert g["format"] == "smartshapes.parts.graph" and len(g["nodes"]) == 20 and all({"id", "type", "bbox"} <= set(n) for n in g["nodes"])
    assert _run(capsys, "rules", tmp_path / "a.json", tmp_path / "b.json", "-o", tmp_path / "rules.json")[0] == 0
    code, out, _ = _run(capsys, "cuts", tmp_path / "a.json", tmp_path / "b.json", "--q", "1", "-o", tmp_path / "cuts.json")
    cuts = json.loads((tmp_path / "cuts.json").read_text())
    assert code == 0 and cuts["q"] == 1 and len(cuts["cuts"]) > 10 and f"{len(cuts['cuts'])} matching cuts" in out
    code, out, _ = _run(capsys, "swap", a, b, "--cuts", tmp_path / "cuts.json", "--cut", 2, "-o", tmp_path / "out")
    assert code == 0
    results = sorted(p.name for p in (tmp_path / "out").glob("*.graph.json"))
    assert len(results) == 2 and all((tmp_path / "out" / r.replace(".graph.json", ".glb")).is_file() for r in results)
    for r in results:
        code, out, _ = _run(capsys, "check", tmp_path / "out" / r, "--rules", tmp_path / "rules.json")
        assert code == 0 and json.loads(out)["ok"] is True
    # each result reopens as an assembly (the GLB + graph pair)
    assert _run(capsys, "graph", tmp_path / "out" / results[0], "-o", tmp_path / "again.json")[0] == 0


def test_check_reports_violations_as_json_and_exits_1(capsys, tmp_path):
    a = model_path("tractor")
    _run(capsys, "graph", a, "-o", tmp_path / "a.json")
    (tmp_path / "r.json").write_text(json.dumps({"format": "smartshapes.parts.rules", "version": 1, "pairs": [["Plate", "Plate"]]}))
    code, out, _ = _run(capsys, "check", tmp_path / "a.json", "--rules", tmp_path / "r.json")
    d = json.loads(out)
    assert code == 1 and d["ok"] is False and any(v["kind"] == "rule" for v in d["violations"])


def test_vary_writes_pairs_that_pass_check_and_generate_writes_assemblies(capsys, tmp_path):
    for seed in (0, 1):
        assert _run(capsys, "generate", "ball_track", "--seed", seed, "-o", tmp_path / f"t{seed}")[0] == 0
    a, b = tmp_path / "t0.graph.json", tmp_path / "t1.graph.json"
    code, out, _ = _run(capsys, "vary", a, b, "--mode", "cross", "--count", 3, "--validators", "connected", "entry-exit", "-o", tmp_path / "v")
    assert code == 0 and "distinct plausible cross variations" in out
    report = json.loads((tmp_path / "v" / "vary.json").read_text())
    assert report["count"] == 3
    _run(capsys, "rules", a, b, "-o", tmp_path / "rules.json")
    for v in report["variations"]:
        assert (tmp_path / "v" / f"{v['name']}.glb").is_file()
        code, out, _ = _run(capsys, "check", tmp_path / "v" / f"{v['name']}.graph.json", "--rules", tmp_path / "rules.json")
        assert code == 0, out
    code, out, _ = _run(capsys, "vary", a, "--mode", "in", "--count", 2, "-o", tmp_path / "vi")
    assert code == 0


def test_user_errors_are_one_line_with_exit_2(capsys, tmp_path):
    code, _, err = _run(capsys, "graph", tmp_path / "none.mpd", "-o", tmp_path / "g.json")
    assert code == 2 and "none.mpd: does not exist" in err
    lib = tmp_path / "lib"
    (lib / "parts").mkdir(parents=True)
    (lib / "p").mkdir()
    (lib / "m.ldr").write_text("1 16 0 0 0 1 0 0 0 1 0 0 0 1 3005.dat\n")
    code, _, err = _run(capsys, "graph", lib / "m.ldr", "-o", tmp_path / "g.json")
    assert code == 2 and "'3005.dat'" in err and str(lib / "m.ldr") in err
    _run(capsys, "generate", "castle", "-o", tmp_path / "c")
    code, _, err = _run(capsys, "swap", tmp_path / "c.graph.json", "--cut", 100000, "-o", tmp_path / "o")
    assert code == 2 and "--cut 100000" in err
    code, _, err = _run(capsys, "vary", tmp_path / "c.graph.json", "--mode", "cross", "-o", tmp_path / "o")
    assert code == 2 and "needs two assemblies" in err
