"""The CLI's side of the input contract (issue 17 item 2, issue 18 item 12).

* every numeric option of every verb is parsed by a bounded ``smartshapes.cli_types`` type, and
  refuses NaN, infinities, 1e400, words and out-of-range values with one line (exit 2);
* every coordinate option takes negative numbers as written (``--at -1.5,0,2``);
* ``main()`` turns an unexpected exception into one line with "please report" (exit 3), ``-vv``
  shows the traceback; OS errors (unwritable, full) are one line (exit 2); a closed pipe is quiet;
* the numba cache falls back to a temporary folder when nothing else is writable;
* ``fluids paste`` refuses a paste that lands nowhere, and leaves the output untouched.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rel import REPO, SECRET, bounded_cli

from smartshapes import cli as cli_mod
from smartshapes.cli import build_parser, main
from smartshapes.cli_types import walk_actions


def _actions(parser=None):
    return list(walk_actions(parser or build_parser()))


def _is_value_option(a) -> bool:
    return a.option_strings and a.nargs != 0 and not isinstance(a, (argparse._HelpAction, argparse._VersionAction))


def test_no_numeric_option_is_left_with_a_bare_int_or_float(monkeypatch):
    monkeypatch.setattr(cli_mod, "_harden", lambda parser: None)  # look at the options as the verbs declare them
    bare = [f"{prog} {'/'.join(a.option_strings) or a.dest}" for prog, a in _actions() if a.type in (int, float)]
    assert not bare, "options without a bounded cli_types type: " + ", ".join(bare)


def _bounded(a) -> bool:
    return hasattr(a.type, "range")


def test_every_typed_option_refuses_non_finite_and_garbage_values():
    failures = []
    n = 0
    for prog, a in _actions():
        if not _bounded(a):
            continue
        n += 1
        for bad in ("nan", "inf", "-inf", "1e400", "abc", "", "1,2,nan", "0x10", SECRET):
            try:
                a.type(bad)
            except argparse.ArgumentTypeError:
                continue
            if bad in ("abc",) and getattr(a.type, "__name__", "") == "number or auto":
                continue
            failures.append(f"{prog} {a.option_strings or a.dest} accepted {bad!r}")
    assert n >= 60, f"only {n} typed options found"
    assert not failures, "\n".join(failures)


def test_integer_options_refuse_fractions_and_their_bounds_hold():
    for prog, a in _actions():
        if getattr(a.type, "__name__", "") != "integer":
            continue
        lo, hi = (int(x) for x in a.type.range.split(".."))
        for bad in ("1.5", "1e3", str(lo - 1), str(hi + 1)):
            with pytest.raises(argparse.ArgumentTypeError):
                a.type(bad)
        assert a.type(str(lo)) == lo and a.type(str(hi)) == hi


def _dummy_argv(parser: argparse.ArgumentParser, option: str, value: str) -> list[str]:
    """``[option, value]`` plus placeholder positionals so that ``parser`` can parse it alone (its
    required options are made optional: only the value of ``option`` is at stake)."""
    argv = [option, value]
    for a in parser._actions:
        if a.option_strings:
            a.required = False
            continue
        if isinstance(a, argparse._SubParsersAction):
            continue
        n = 1 if a.nargs in (None, "+") else 0
        if a.choices:
            argv += [str(next(iter(a.choices)))] * n
        else:
            argv += ["placeholder"] * n
    return argv


def _coordinate_options():
    out = []
    seen = {}
    stack = [build_parser()]
    while stack:
        p = stack.pop()
        if id(p) in seen:
            continue
        seen[id(p)] = p
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            elif _is_value_option(a) and getattr(a.type, "__name__", "") in ("2 numbers", "3 numbers", "4 numbers", "12 numbers", "points"):
                out.append((p, a))
    return out


def _negative_value(a) -> str:
    name = a.type.__name__
    if name == "points":
        return "-1.5,-2 -3,4 -0.5,-.25"
    k = int(name.split()[0])
    return ",".join(["-1.5", "0", "-.5", "2"] * 3)[:None] if k == 12 else ",".join(["-1.5", "0", "2", "-3"][:k])


def test_every_coordinate_option_takes_negative_numbers_as_written():
    opts = _coordinate_options()
    assert len(opts) >= 10, [a.option_strings for _, a in opts]
    failures = []
    for p, a in opts:
        value = _negative_value(a)
        if a.type.__name__ == "12 numbers":
            value = ",".join(["-1.5"] * 12)
        for argv in (_dummy_argv(p, a.option_strings[-1], value), _dummy_argv(p, a.option_strings[0], value)):
            try:
                ns = p.parse_args(argv)
            except SystemExit:
                failures.append(f"{p.prog} {' '.join(argv)}")
                continue
            got = getattr(ns, a.dest)
            if isinstance(got, list) and len(got) == 1:  # nargs="+" / action="append" options
                got = got[0]
            if got != value and got != a.type(value):
                failures.append(f"{p.prog} {a.option_strings[0]}: parsed as {got!r}")
    assert not failures, "\n".join(failures)


def test_negative_numbers_reach_the_verbs_through_main(samples, tmp_path, capsys):
    out = tmp_path / "moved.json"
    assert main(["worldbrush", "move", str(samples["world"]), "--rect", "-1,-1,20,20", "--by", "-0.5,-0.25", "-o", str(out)]) == 0
    assert out.exists()
    out2 = tmp_path / "house2.json"
    assert main(["grammars", "deform", str(samples["object"]), "--tool", "translate", "--at", "-1.5,0,2", "--by", "-0.1,0,0.2", "-o", str(out2)]) == 0
    assert out2.exists()


@pytest.mark.parametrize(
    "argv, option",
    [
        (["fluids", "render", "{bumps}", "--frames", "0:4:0", "-o", "{tmp}/r.png"], "--frames"),
        (
            [
                "worldbrush",
                "gradient",
                "{world}",
                "--palette",
                "{palette}",
                "--from",
                "village",
                "--to",
                "village",
                "--rect",
                "0,0,40,40",
                "--slices",
                "10000000",
                "-o",
                "{tmp}/o.json",
            ],
            "--slices",
        ),
        (["waterfalls", "check", "{scene}", "-t", "{terrain}", "--cell-size", "1e-300"], "--cell-size"),
        (["grammars", "deform", "{object}", "--tool", "sculpt", "--at", "0,0,0", "--by", "1e300,0,0", "-o", "{tmp}/o.json"], "--by"),
        (
            [
                "worldbrush",
                "paste",
                "{world}",
                "--palette",
                "{palette}",
                "--color",
                "village",
                "--rect",
                "0,0,1,1",
                "--influence",
                "nan",
                "-o",
                "{tmp}/o.json",
            ],
            "--influence",
        ),
        (["fluids", "temporality", "{bumps}", "--workers", "0"], "--workers"),
        (["worldbrush", "pipette", "{world}", "--zone", "0,0,40,40", "--name", "x", "--palette", "{tmp}/p.json", "--sweeps", "-5"], "--sweeps"),
        (
            [
                "worldbrush",
                "brush",
                "{world}",
                "--palette",
                "{palette}",
                "--color",
                "village",
                "--stroke",
                "0,0 40,40",
                "--radius",
                "2",
                "--spacing",
                "1e-12",
                "-o",
                "{tmp}/o.json",
            ],
            "dabs",
        ),
        (
            [
                "worldbrush",
                "paste",
                "{world}",
                "--palette",
                "{palette}",
                "--color",
                "village",
                "--rect",
                "0,0,40,40",
                "--tile",
                "1e-300",
                "-o",
                "{tmp}/o.json",
            ],
            "tile",
        ),
        (["demo", "--seed", "-1", "-o", "{tmp}/d"], "--seed"),
        (["fluids", "render", "{bumps}", "--size", "100000x1", "-o", "{tmp}/r.png"], "--size"),
    ],
)
def test_the_issues_bad_options_are_one_line_errors(samples, tmp_path, capsys, argv, option):
    subst = {
        "{bumps}": samples["bumps"],
        "{world}": samples["world"],
        "{palette}": samples["palette"],
        "{scene}": samples["scene"],
        "{terrain}": samples["heightmap_asc"],
        "{object}": samples["object"],
        "{tmp}": tmp_path,
    }
    args = []
    for a in argv:
        for k, v in subst.items():
            a = a.replace(k, str(v))
        args.append(a)
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and option in err[0], (code, err)
    assert not any(p.name.startswith(("o.json", "r.png")) for p in tmp_path.iterdir())


# ------------------------------------------------------------------------------------------
# main(): internal errors, OS errors, broken pipes
# ------------------------------------------------------------------------------------------


def test_an_unexpected_exception_is_one_line_with_please_report(samples, monkeypatch, capsys):
    import smartshapes.core.io as core_io

    def broken(path):
        raise KeyError(f"admin,{SECRET}")

    monkeypatch.setattr(core_io, "describe", broken)
    assert main(["info", str(samples["world"])]) == 3
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "please report" in lines[0] and "KeyError" in lines[0] and "-vv" in lines[0]
    assert SECRET not in err and "Traceback" not in err
    assert main(["-vv", "info", str(samples["world"])]) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and "please report" in err.strip().splitlines()[-1]


def test_a_missing_dependency_names_the_package_and_this_python_but_our_own_module_is_a_bug(samples, monkeypatch, capsys):
    """A Python without numba (smartshapes run from a source tree with another interpreter) is an
    environment error saying what to install, not "internal error ... please report"."""
    import smartshapes.core.io as core_io

    def no_numba(path):
        raise ModuleNotFoundError("No module named 'numba'", name="numba")

    monkeypatch.setattr(core_io, "describe", no_numba)
    assert main(["info", str(samples["world"])]) == 2
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1 and "'numba' is not installed" in line and sys.executable in line and "pip install numba" in line

    def no_ours(path):
        raise ModuleNotFoundError("No module named 'smartshapes.gone'", name="smartshapes.gone")

    monkeypatch.setattr(core_io, "describe", no_ours)
    assert main(["info", str(samples["world"])]) == 3 and "please report" in capsys.readouterr().err


def test_a_closed_pipe_exits_quietly(samples):
    r, w = os.pipe()
    os.close(r)
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    p = subprocess.run(
        [sys.executable, "-m", "smartshapes", "info", str(samples["world"]), "--json"], stdout=w, stderr=subprocess.PIPE, env=env, timeout=120
    )
    os.close(w)
    assert p.returncode == cli_mod.EXIT_BROKEN_PIPE and p.stderr == b"", p.stderr.decode()[-2000:]


def test_an_unwritable_output_location_is_one_line(samples, tmp_path):
    for target in ("/sys/out.json", str(tmp_path / "missing" / "out.json"), str(tmp_path)):
        r = bounded_cli("grammars", "new", "house", "--size", "1", "-o", target, timeout=120)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, (target, r.stderr)


def test_a_full_disk_is_one_line_and_leaves_nothing_behind(samples, tmp_path):
    """RLIMIT_FSIZE makes every write past 4 kB fail with EFBIG, as a full disk does with ENOSPC."""
    import resource
    import signal

    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    (tmp_path / "out.json").write_text("previous")
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    r = subprocess.run(
        [sys.executable, "-m", "smartshapes", "grammars", "new", "tree", "-o", str(tmp_path / "out.json")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        preexec_fn=small_files,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "out.json" in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert (tmp_path / "out.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_the_cli_starts_when_no_cache_folder_is_writable(tmp_path):
    """A copy of the package whose __pycache__ folders are files, HOME a file, NUMBA_CACHE_DIR unusable."""
    pkg = tmp_path / "site" / "smartshapes"
    shutil.copytree(REPO / "src" / "smartshapes", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for d in [pkg, *[p for p in pkg.rglob("*") if p.is_dir()]]:
        (d / "__pycache__").write_text("not a folder")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update(HOME="/etc/hostname", PYTHONPATH=str(tmp_path / "site"), PYTHONDONTWRITEBYTECODE="1")
    code = "import os, smartshapes; from smartshapes.core import spatial; import numpy as np; print('CACHE', os.environ.get('NUMBA_CACHE_DIR'))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "smartshapes-numba-cache" in r.stdout
    r = subprocess.run([sys.executable, "-m", "smartshapes", "--version"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and r.stdout.startswith("smartshapes"), r.stderr[-3000:]
    env["NUMBA_CACHE_DIR"] = "/etc/hostname/numba"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and "smartshapes-numba-cache" in r.stdout, r.stderr[-3000:]


# ------------------------------------------------------------------------------------------
# fluids paste: no success when nothing lands
# ------------------------------------------------------------------------------------------


def test_a_paste_that_lands_nowhere_is_an_error_and_writes_nothing(samples, tmp_path, capsys):
    out = tmp_path / "pasted"
    code = main(["fluids", "paste", str(samples["bumps"]), str(samples["stf"]), "--at", "1e6,1e6,1e6", "--frame", "0", "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nothing lands" in err[0], err
    assert not out.exists() and not any(p.name.startswith(".") for p in tmp_path.iterdir())
