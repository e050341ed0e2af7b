"""Only the editor's own page, with its token, may drive the editor; files stay in its working folder.

Issue 17, item 1: a page on any other site (or another port of this machine) must not be able to
connect to the editor's WebSocket, even if it knew the token; a request without the token gets
nothing of the editor; Open and Save stay inside the working folder with symlinks resolved; and
error messages name files, never their contents.
"""

from __future__ import annotations

import asyncio
import http.server
import json
import os
import threading
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from smartshapes.editor.app import EditorApp
from smartshapes.editor.security import AccessGuard, Workspace, new_token
from smartshapes.errors import EditorError, SmartShapesError


def wait_for(predicate, timeout: float, *, what: str):
    import time

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)


VISER_PROTOCOL = "viser-v1.1.1"


# --- the guard's rules, without a server ----------------------------------------------------------
def test_tokens_are_random_and_url_safe():
    tokens = {new_token() for _ in range(50)}
    assert len(tokens) == 50
    assert all(len(t) >= 32 and t.replace("-", "").replace("_", "").isalnum() for t in tokens)
    with pytest.raises(EditorError):
        new_token(4)


@pytest.mark.parametrize(
    "origin, host, allowed",
    [
        ("http://127.0.0.1:8080", "127.0.0.1:8080", True),
        ("http://localhost:8080", "localhost:8080", True),
        ("http://[::1]:8080", "[::1]:8080", True),
        (None, "127.0.0.1:8080", True),  # not a browser: only the token counts
        ("http://127.0.0.1:8081", "127.0.0.1:8080", False),  # another port of this machine
        ("http://evil.example", "127.0.0.1:8080", False),
        ("http://evil.example:8080", "evil.example:8080", False),  # DNS rebinding
        ("null", "127.0.0.1:8080", False),  # sandboxed iframes, file:// pages
        ("file://", "127.0.0.1:8080", False),
        ("http://127.0.0.1:99999", "127.0.0.1:8080", False),
    ],
)
def test_origin_must_be_the_editors_own(origin, host, allowed):
    g = AccessGuard(new_token(), "127.0.0.1", 8080)
    assert g.allows_origin(origin, host) is allowed


def test_host_header_must_name_this_machine_on_loopback():
    g = AccessGuard(new_token(), "127.0.0.1", 8080)
    assert g.allows_host("127.0.0.1:8080") and g.allows_host("localhost:8080")
    assert not g.allows_host("evil.example:8080")
    assert not g.allows_host("127.0.0.1:9999")
    assert not g.allows_host(None)
    wide = AccessGuard(new_token(), "0.0.0.0", 8080)
    assert wide.allows_host("myhost.lan:8080")
    assert wide.allows_origin("http://myhost.lan:8080", "myhost.lan:8080")
    assert not wide.allows_origin("http://evil.example:8080", "myhost.lan:8080")


def test_token_must_be_the_whole_first_path_segment():
    tok = new_token()
    g = AccessGuard(tok, "127.0.0.1", 8080)
    assert g.strip_token(f"/{tok}/") == "/"
    assert g.strip_token(f"/{tok}") == "/"
    assert g.strip_token(f"/{tok}/index.html?x=1") == "/index.html"
    assert g.strip_token(f"/{tok}x/") is None
    assert g.strip_token(f"/{tok[:-1]}/") is None
    assert g.strip_token("/") is None
    assert g.strip_token(f"/index.html?token={tok}") is None


# --- a real server ----------------------------------------------------------------------------------
@pytest.fixture
def confined(tmp_path):
    """An editor whose working folder is tmp_path/work, with a secret file outside it."""
    work = tmp_path / "work"
    work.mkdir()
    secret = tmp_path / "secret.csv"
    secret.write_text("user,password\nadmin,hunter2\n")
    (work / "escape").symlink_to(tmp_path)  # a symlink that leads out of the working folder
    app = EditorApp(host="127.0.0.1", port=0, root=work)
    app.start()
    try:
        yield app, work, secret
    finally:
        app.stop()


def _base(app) -> str:
    return f"http://127.0.0.1:{app.ui.port}"


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            r.read()
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_http_needs_the_token(confined):
    app, _, _ = confined
    assert app.url.startswith(_base(app) + "/") and app.url.endswith("/")
    assert _status(app.url) == 200
    assert _status(_base(app) + "/") == 403
    assert _status(_base(app) + "/index.html") == 403
    assert _status(_base(app) + "/" + new_token() + "/") == 403
    with urllib.request.urlopen(app.url, timeout=10) as r:
        assert r.headers["X-Frame-Options"] == "DENY"  # no other site may frame the editor either


def _ws_connect(app, path: str, origin: str | None) -> str:
    import websockets

    async def go() -> str:
        headers = {"Origin": origin} if origin else {}
        try:
            async with websockets.connect(
                f"ws://127.0.0.1:{app.ui.port}{path}", subprotocols=[VISER_PROTOCOL], additional_headers=headers, open_timeout=10
            ) as ws:
                await asyncio.wait_for(ws.recv(), 10)
                return "open"
        except websockets.exceptions.InvalidStatus as e:
            return f"refused {e.response.status_code}"

    # in a thread of its own: Playwright's sync API may own this thread's event loop
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, go()).result(timeout=60)


def test_websocket_needs_token_and_own_origin(confined):
    app, _, _ = confined
    tok = app.ui.guard.token
    assert _ws_connect(app, f"/{tok}", _base(app)) == "open"
    assert _ws_connect(app, f"/{tok}", None) == "open"
    assert _ws_connect(app, "/", _base(app)) == "refused 403"
    assert _ws_connect(app, f"/{new_token()}", _base(app)) == "refused 403"
    assert _ws_connect(app, f"/{tok}", "http://evil.example") == "refused 403"
    assert _ws_connect(app, f"/{tok}", f"http://127.0.0.1:{app.ui.port + 1}") == "refused 403"


def test_open_and_save_stay_in_the_working_folder(confined):
    app, work, secret = confined
    ui = app.ui
    ui.call(app.activate, "terrain")
    np.save(work / "dem.npy", np.arange(64, dtype=np.float32).reshape(8, 8))
    ui.call(app.open_path, "dem.npy")  # relative: from the working folder
    assert app.active.name == "terrain"

    for outside in (str(secret), "../secret.csv", "escape/secret.csv", "/etc/passwd"):
        with pytest.raises(EditorError, match="outside the editor's working folder") as err:
            ui.call(app.open_path, outside)
        assert "hunter2" not in str(err.value) and "root:" not in str(err.value)

    target = Path("/etc") / f"smartshapes-{new_token(16)}.npy"
    for where in (str(target), "../written.npy", "escape/written.npy"):
        with pytest.raises(EditorError, match="outside"):
            ui.call(app.save_path, where)
    assert not target.exists() and not (work.parent / "written.npy").exists()

    saved = ui.call(app.save_path, "copy.npy")
    assert saved == (work / "copy.npy").resolve() and saved.is_file()


def test_the_command_line_file_is_trusted_and_saved_back_to_itself(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    dem = tmp_path / "outside.npy"
    np.save(dem, np.ones((6, 6), dtype=np.float32))
    app = EditorApp(port=0, path=dem, root=work)
    app.start()
    try:
        assert app.active.name == "terrain"
        before = dem.stat().st_mtime_ns
        os.utime(dem, ns=(before - 10**9, before - 10**9))
        assert app.ui.call(app.save_path, "") == dem.resolve()
        assert dem.stat().st_mtime_ns != before - 10**9
        with pytest.raises(EditorError, match="outside"):
            app.ui.call(app.save_path, str(tmp_path / "other.npy"))
    finally:
        app.stop()


def test_page_path_fields_are_confined_too(confined):
    app, work, secret = confined
    wf = app.ui.call(app.activate, "waterfalls")
    wf.terrain_path.value = str(secret)
    with pytest.raises(EditorError, match="outside"):
        app.ui.call(wf._on_load_terrain, None)
    wb = app.ui.call(app.activate, "worldbrush")
    with pytest.raises(SmartShapesError, match="outside"):
        app.ui.call(wb.save_palette_file, "/etc/smartshapes-palette.json")
    assert not Path("/etc/smartshapes-palette.json").exists()
    fl = app.ui.call(app.activate, "fluids")
    with pytest.raises(EditorError, match="outside"):
        app.ui.call(fl.open_sequence, str(secret.parent))


def test_errors_name_files_not_their_contents(confined):
    app, work, _ = confined
    leaky = work / "leaky.csv"
    leaky.write_text("user,password\nadmin,hunter2\n")
    app.ui.call(app.activate, "worldbrush")
    with pytest.raises(SmartShapesError) as err:
        app.ui.call(app.open_path, "leaky.csv")
    assert "hunter2" not in str(err.value) and "admin" not in str(err.value)


# --- a real browser on another origin ----------------------------------------------------------------
class _AttackerSite:
    """A web page on another port of this machine that tries to drive the editor."""

    def __init__(self, page_html: str):
        body = page_html.encode()

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


_ATTACK = """<!doctype html><title>innocent page</title><script>
window.results = {};
function attempt(name, url) {
  return new Promise(resolve => {
    let ws;
    try { ws = new WebSocket(url, ["%(protocol)s"]); } catch (e) { resolve("throw"); return; }
    let got = null;
    ws.onopen = () => { got = "open"; };
    ws.onmessage = () => { got = "message"; ws.close(); resolve("message"); };
    ws.onerror = () => { if (!got) resolve("error"); };
    ws.onclose = () => { resolve(got || "closed"); };
    setTimeout(() => resolve(got || "timeout"), 8000);
  }).then(r => { window.results[name] = r; });
}
window.done = Promise.all([
  attempt("with_token", "%(ws)s/%(token)s"),
  attempt("without_token", "%(ws)s/"),
  fetch("%(http)s/%(token)s/", {mode: "no-cors"}).then(() => "opaque").catch(() => "blocked")
    .then(r => { window.results.fetch = r; }),
]);
</script>"""


@pytest.mark.browser
def test_a_page_from_another_origin_cannot_connect(browser, confined):
    app, _, _ = confined
    tok = app.ui.guard.token
    base = _base(app)
    html = _ATTACK % {"protocol": VISER_PROTOCOL, "ws": base.replace("http://", "ws://"), "http": base, "token": tok}
    clients_before = len(app.ui.clients())
    with _AttackerSite(html) as site:
        context = browser.new_context()
        try:
            page = context.new_page()
            page.goto(site.url)
            page.evaluate("() => window.done")
            results = page.evaluate("() => window.results")
        finally:
            context.close()
    # even knowing the token (the worst case), the other origin's socket never opens
    assert results["with_token"] in ("error", "closed"), results
    assert results["without_token"] in ("error", "closed"), results
    assert len(app.ui.clients()) == clients_before
    assert "cross-origin WebSocket refused" in app.ui.guard.refused
    # and the editor's own page, with its token, still connects
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(app.url)
        wait_for(lambda: len(app.ui.clients()) > clients_before, 60, what="the editor's own page to connect")
    finally:
        context.close()


def test_refused_page_says_what_to_do(confined):
    app, _, _ = confined
    try:
        urllib.request.urlopen(_base(app) + "/", timeout=10)
    except urllib.error.HTTPError as e:
        text = e.read().decode()
        assert "token" in text and "smartshapes edit" in text
        assert app.ui.guard.token not in text
    else:  # pragma: no cover
        pytest.fail("the editor answered without its token")


def test_cli_prints_the_tokened_url(tmp_path):
    import subprocess
    import sys
    import time

    env = dict(os.environ, SMARTSHAPES_EDITOR_TOKEN="t" * 32)
    proc = subprocess.Popen(
        [sys.executable, "-m", "smartshapes", "edit", "--port", "0", "--root", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        assert "/" + "t" * 32 + "/" in line, line
        url = line.split("open ", 1)[1].split()[0]
        deadline = time.monotonic() + 30
        while _status(url) != 200:
            assert time.monotonic() < deadline
            time.sleep(0.2)
        assert _status(url.rsplit("/", 2)[0] + "/") == 403
        assert str(tmp_path) in proc.stdout.readline()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert json.dumps(proc.returncode) in ("0", "-15")
