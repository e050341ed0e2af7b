"""The smartshapes command line: help, exit codes, one-line errors."""

import subprocess
import sys

import pytest

from smartshapes.cli import TOOLS, main


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "smartshapes", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_help_explains_each_tool_concept_in_one_line(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name, section, concept in TOOLS:
        assert name in out and section in out
    for cmd in ("demo", "edit", "info"):
        assert cmd in out


def test_python_dash_m_and_version():
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("smartshapes ")


def test_no_command_prints_help_and_succeeds(capsys):
    assert main([]) == 0
    assert "usage: smartshapes" in capsys.readouterr().out


def test_unknown_command_is_a_usage_error():
    r = run("frobnicate")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_info_on_missing_file_prints_one_line_and_exits_2(tmp_path):
    r = run("info", str(tmp_path / "nope.obj"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "nope.obj" in lines[0] and lines[0].startswith("smartshapes: error:")
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("content", [b"", b"\x00\x01garbage", b"v 1 2\nf 1 2 3\n"])
def test_info_on_corrupt_mesh_gives_no_traceback(tmp_path, content):
    p = tmp_path / "bad.obj"
    p.write_bytes(content)
    r = run("info", str(p))
    assert r.returncode == 2, r.stdout
    assert "bad.obj" in r.stderr and "Traceback" not in r.stderr


def test_info_describes_a_real_heightmap_and_sequence(shared):
    r = run("info", "--json", str(shared("terrain", "hugo_site.asc")))
    assert r.returncode == 0, r.stderr
    import json

    d = json.loads(r.stdout)
    assert d["kind"] == "heightmap" and d["shape"] == [55, 76] and d["nodata_cells"] == 2028
    r = run("info", str(shared("fluids", "drop_splash")))
    assert r.returncode == 0 and "frames" in r.stdout and "60" in r.stdout


def test_info_describes_a_complex_object(tmp_path):
    from smartshapes.objects.tree import lsystem_tree

    p = tmp_path / "tree.json"
    p.write_text(lsystem_tree(seed=3, depth=2).to_json())
    r = run("info", "--json", str(p))
    import json

    d = json.loads(r.stdout)
    assert d["kind"] == "complex object" and d["types"]["tree"] == 1 and d["elements"] == len(lsystem_tree(seed=3, depth=2))
    assert d["coherency"]["violations"] == 0 and d["coherency"]["checks"] > 0  # the tree grammar's checks (3.1.2)


def test_info_reports_the_coherency_violations_of_a_complex_object(tmp_path):
    """The same summary for every tool's complex object: a tree whose sub-branch was pulled off its parent."""
    import json

    import numpy as np

    from smartshapes.objects.tree import lsystem_tree
    from smartshapes.grammars import get_grammar

    tree = lsystem_tree(seed=3, depth=2)
    kid = next(e for e in tree.of_type("branch") if e.parent is not None and e.parent.type == "branch")
    kid.params["start"] = np.asarray(kid.params["start"], dtype=float) + [0.5, 0.0, 0.0]
    expected = get_grammar("tree").checks.violations(tree)
    assert expected
    p = tmp_path / "pulled.json"
    p.write_text(tree.to_json())
    r = run("info", "--json", str(p))
    assert r.returncode == 0, r.stderr
    co = json.loads(r.stdout)["coherency"]
    assert co["violations"] == len(expected) and co["first"] == [str(v) for v in expected[:5]]


@pytest.mark.slow
def test_demo_command_writes_the_gallery(tmp_path):
    r = run("-q", "demo", "--out", str(tmp_path / "out"), "--seed", "4")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "index.html").exists()
    assert "index.html" in r.stdout


def test_edit_serves_the_editor_on_localhost_and_stops_on_sigterm(shared):
    import re
    import signal
    import urllib.error
    import urllib.request

    dem = shared("terrain", "hugo_site.asc")
    p = subprocess.Popen(
        [sys.executable, "-m", "smartshapes", "edit", "terrain", str(dem), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = p.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+)(/[A-Za-z0-9_-]{32,}/)", line)
        assert m, line + p.stderr.read()
        with urllib.request.urlopen(m.group(1) + m.group(2), timeout=30) as r:  # the URL with its token
            assert r.status == 200 and b"<html" in r.read(2000).lower()
        with pytest.raises(urllib.error.HTTPError, match="403"):  # and nothing without it
            urllib.request.urlopen(m.group(1) + "/", timeout=30)
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=30) == 0
    finally:
        if p.poll() is None:
            p.kill()


def test_edit_with_a_bad_file_fails_before_serving(tmp_path):
    bad = tmp_path / "broken.asc"
    bad.write_text("ncols 3\nnrows 2\n")
    r = run("edit", "terrain", str(bad), "--port", "0")
    assert r.returncode == 2 and "broken.asc" in r.stderr and "Traceback" not in r.stderr
