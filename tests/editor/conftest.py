"""Browser test harness for the editor: headless Debian chromium (Playwright) on an in-process server.

Fixtures, reused by every tool page's tests:

``browser`` (session)
    One chromium for the whole run, software WebGL through SwiftShader. WebGL2 is checked at
    launch (its renderer is logged), so a chromium without WebGL fails loudly. Without
    ``/usr/bin/chromium`` browser tests fail under ``CI=true`` and are skipped elsewhere.
``editor_app``
    A fresh :class:`~smartshapes.editor.app.EditorApp` on a free port (stopped afterwards).
``editor_page``
    The editor open in a new browser tab, connected and rendered: an :class:`EditorPage` with
    ``screenshot(name) -> Path`` (PNG under ``test-artifacts/editor/``), ``frame()`` (JPEG bytes
    for polling), ``is_not_blank``, ``image_difference``, ``wait_for_picture``,
    ``wait_page_camera``, ``click_world``, ``drag_world``, ``to_screen``, ``click_text``,
    ``fill_text``, ``choose``, ``status_text``, ``idle`` and ``wait_for``.

Mark browser tests ``@pytest.mark.browser``. Act as a user through the page (clicks, typing) and
assert on Python state (``editor_app.pages[...]``, documents) with :meth:`EditorPage.wait_for`;
never sleep blindly. The software-WebGL notice and notifications sit at the top left and the
GUI panel at the top right: the 3D checks use the canvas region away from both
(:data:`SCENE_BOX`).
"""

from __future__ import annotations

import io
import logging
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from shared_data import ARTIFACTS, in_ci

log = logging.getLogger("smartshapes.tests.editor")

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",  # never --use-gl=swiftshader: it gives no WebGL at all
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
VIEWPORT = {"width": 1280, "height": 800}
SCREENSHOTS = ARTIFACTS / "editor"
#: fractions (x0, y0, x1, y1) of the viewport where only the 3D scene shows: right of the
#: notifications, left of the GUI panel
SCENE_BOX = (0.05, 0.25, 0.72, 0.95)
#: standard deviation (0-255 grey levels) above which the scene region is "not blank"
BLANK_STD = 6.0
#: first render under SwiftShader on 2 cores can take ~20 s
RENDER_TIMEOUT = 90.0

_WEBGL_PROBE = """() => {
  const gl = document.createElement('canvas').getContext('webgl2');
  if (!gl) return null;
  const ext = gl.getExtension('WEBGL_debug_renderer_info');
  return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
}"""


# --- helpers usable without a browser ---------------------------------------------------------------
def wait_for(predicate: Callable[[], Any], timeout: float = 30.0, *, interval: float = 0.05, what: "str | Callable[[], str]" = "condition") -> Any:
    """Poll ``predicate`` until it returns something truthy (returned); fail after ``timeout`` s.

    ``what`` may be a callable, evaluated when the wait fails (to say what the page shows then)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what() if callable(what) else what}")
        time.sleep(interval)


def _grey(image: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(image)).convert("L"), dtype=np.float64)


def scene_region(image: bytes, box: tuple[float, float, float, float] = SCENE_BOX) -> np.ndarray:
    """Grey levels (h, w) of the part of a screenshot (PNG or JPEG bytes) where only the 3D view shows."""
    g = _grey(image)
    h, w = g.shape
    x0, y0, x1, y1 = box
    return g[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]


def is_not_blank(image: bytes, *, threshold: float = BLANK_STD, box: tuple[float, float, float, float] = SCENE_BOX) -> bool:
    """True when the scene region has some picture in it (pixel standard deviation > threshold)."""
    return float(scene_region(image, box).std()) > threshold


def image_difference(a: bytes, b: bytes, *, box: tuple[float, float, float, float] = SCENE_BOX) -> float:
    """Mean absolute grey-level difference (0-255) of two screenshots' scene regions."""
    return float(np.abs(scene_region(a, box) - scene_region(b, box)).mean())


def project(camera: Any, point: Any, canvas: tuple[float, float, float, float]) -> tuple[float, float]:
    """Page pixel (x, y) of a world point seen by a browser camera (pinhole, vertical fov).

    ``camera`` is a :class:`~smartshapes.editor.adapter.CameraView` (OpenCV axes: +z forward, +y
    down); ``canvas`` is the canvas's (left, top, width, height) in CSS pixels.
    """
    from smartshapes.core.transforms import wxyz_to_matrix

    R = np.asarray(wxyz_to_matrix(camera.wxyz))[:3, :3]
    p = R.T @ (np.asarray(point, dtype=np.float64) - camera.position)
    if p[2] <= 0:
        raise AssertionError(f"world point {np.round(point, 3).tolist()} is behind the camera")
    left, top, width, height = canvas
    f = (height / 2) / np.tan(camera.fov / 2)  # focal length in pixels, square pixels
    return left + width / 2 + f * p[0] / p[2], top + height / 2 + f * p[1] / p[2]


_CLICK_TIMED = """([label, pattern, timeout]) => new Promise((resolve) => {
  const status = () => { const el = [...document.querySelectorAll('p')].filter(p => /^(Status|Warning|Error):/.test(p.innerText)).pop(); return el ? el.innerText : ''; };
  const button = [...document.querySelectorAll('button')].find(b => b.innerText.trim() === label);
  if (!button) { resolve(null); return; }
  const t0 = performance.now();
  const obs = new MutationObserver(() => { if (status().includes(pattern)) { obs.disconnect(); resolve(performance.now() - t0); } });
  obs.observe(document.body, {subtree: true, childList: true, characterData: true});
  setTimeout(() => { obs.disconnect(); resolve(null); }, timeout);
  button.click();
})"""


# --- the page helper ------------------------------------------------------------------------------
_FRONT: Any = None  # the page last brought to front


class EditorPage:
    """The editor open in a browser tab, with the actions a test needs."""

    def __init__(self, page: Any, app: Any, name: str, client_id: int | None = None):
        self.page = page
        self.app = app
        self.name = name
        self.client_id = client_id
        self._browser: Any = None

    def front(self) -> None:
        """Make this tab the active one: headless chromium gives a background tab no animation
        frames, so neither its picture nor Playwright's clicks would move."""
        global _FRONT
        if _FRONT is not self.page:
            self.page.bring_to_front()
            _FRONT = self.page

    @property
    def session(self) -> Any:
        """This tab's editor session (its pages, documents, undo and status)."""
        return self.app.session(self.client_id)

    @property
    def ui(self) -> Any:
        """This tab's session adapter (its job runner, camera, status)."""
        return self.session.ui

    def new_tab(self, name: str = "tab2") -> "EditorPage":
        """Another browser tab on the same editor, in its own window (a background tab of the same
        window gets no animation frames, so Playwright could not act on both); closed with this one."""
        context = self.page.context.browser.new_context(viewport=VIEWPORT)
        self.extra_contexts.append(context)
        return _open_tab(context, self.app, f"{self.name}-{name}")

    extra_contexts: list = []

    def click_timed(self, label: str, pattern: str, timeout: float = RENDER_TIMEOUT) -> float:
        """Click the button ``label`` in the page and return the seconds (browser clock) until the
        status line says ``pattern``: what the user waits, without Playwright's own checks."""
        self.front()
        ms = self.page.evaluate(_CLICK_TIMED, [label, pattern, timeout * 1000])
        if ms is None:
            pytest.fail(f"the status line did not say {pattern!r} within {timeout:.0f} s of clicking {label} (it says {self.status_text()!r})")
        return ms / 1000.0

    # pictures
    def screenshot(self, name: str) -> Path:
        """Save a full-page PNG to ``test-artifacts/editor/<test>-<name>.png`` and return its path."""
        self.front()
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        path = SCREENSHOTS / f"{self.name}-{name}.png"
        self.page.screenshot(path=str(path), timeout=RENDER_TIMEOUT * 1000)
        return path

    def screenshot_path(self, name: str) -> Path:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        return SCREENSHOTS / f"{self.name}-{name}.png"

    def frame(self) -> bytes:
        """The page as JPEG bytes, for polling (several times cheaper than a PNG under SwiftShader)."""
        self.front()
        # a frame under SwiftShader can take tens of seconds on a loaded 2-core machine
        return self.page.screenshot(type="jpeg", quality=85, timeout=RENDER_TIMEOUT * 1000)

    is_not_blank = staticmethod(is_not_blank)
    image_difference = staticmethod(image_difference)

    def wait_for_picture(self, *, different_from: bytes | None = None, min_difference: float = 2.0, timeout: float = RENDER_TIMEOUT) -> bytes:
        """Screenshots until the scene region is not blank (and differs from ``different_from``)."""

        def ready() -> bytes | None:
            png = self.frame()
            if not is_not_blank(png):
                return None
            if different_from is not None and image_difference(png, different_from) < min_difference:
                return None
            return png

        return wait_for(ready, timeout, interval=0.2, what="the 3D view to render" + (" a new picture" if different_from else ""))

    # waiting
    wait_for = staticmethod(wait_for)

    def idle(self, timeout: float = 120.0) -> None:
        """Wait until this tab's session has handled every event received so far."""
        self.ui.wait_idle(timeout)

    def wait_camera(self, position: Any, look_at: Any, timeout: float = 30.0) -> Any:
        """Wait until the browser reports a camera at ``position`` looking at ``look_at``."""
        scale = max(1e-6, float(np.linalg.norm(np.subtract(position, look_at))))

        def arrived():
            cam = self.ui.client_camera()
            if cam is None:
                return None
            close = np.linalg.norm(cam.position - position) < 1e-3 * scale and np.linalg.norm(cam.look_at - look_at) < 1e-3 * scale
            return cam if close else None

        return wait_for(arrived, timeout, what=f"the browser camera to reach {np.round(position, 2).tolist()}")

    def wait_page_camera(self) -> Any:
        """Wait until the browser's camera is the one the active page asked for."""
        self.idle()
        s = self.session
        return self.wait_camera(*s.ui.call(lambda: s.active.camera()))

    # pointer
    def canvas_box(self) -> tuple[float, float, float, float]:
        box = self.page.locator("canvas").first.bounding_box()
        assert box is not None, "the 3D canvas is not on the page"
        return box["x"], box["y"], box["width"], box["height"]

    def to_screen(self, point: Any) -> tuple[float, float]:
        cam = self.ui.client_camera()
        assert cam is not None, "the browser has not reported its camera yet"
        return project(cam, point, self.canvas_box())

    def click_world(self, point: Any) -> tuple[float, float]:
        """Click the pixel where world ``point`` (x, y, z) appears; returns the pixel."""
        self.front()
        x, y = self.to_screen(point)
        self.page.mouse.click(x, y)
        return x, y

    def drag_world(self, start: Any, end: Any, *, steps: int = 12) -> None:
        """Press at world ``start``, move in ``steps`` to world ``end``, release."""
        self.front()
        x0, y0 = self.to_screen(start)
        x1, y1 = self.to_screen(end)
        mouse = self.page.mouse
        mouse.move(x0, y0)
        mouse.down()
        mouse.move(x1, y1, steps=steps)
        mouse.up()

    # GUI
    def click_text(self, label: str) -> None:
        """Click the GUI button labelled ``label``."""
        self.front()
        self.page.get_by_role("button", name=label, exact=True).click()

    def _input(self, label: str) -> Any:
        # viser puts each input in a row with a <label>; its for= does not always match the input
        row = self.page.locator(f"xpath=//label[normalize-space(.)={label!r}]/ancestor::div[contains(@class,'mantine-Flex-root')][1]")
        return row.locator("input").first

    def fill_text(self, label: str, value: Any) -> None:
        """Type ``value`` into the text or number field labelled ``label`` and commit it."""
        self.front()
        field = self._input(label)
        field.fill(str(value))
        field.press("Enter")

    def choose(self, label: str, option: str) -> None:
        """Pick ``option`` in the dropdown labelled ``label``."""
        self.front()
        self.page.get_by_role("combobox", name=label, exact=True).click()  # "Color", not "Color B"
        self.page.get_by_role("option", name=option, exact=True).click()

    def status_text(self) -> str:
        """Text of the editor's status line (``Status: ...`` / ``Error: ...``)."""
        line = self.page.locator("p", has=self.page.locator("strong", has_text=re.compile(r"^(Status|Warning|Error):$"))).last
        return line.inner_text()

    def wait_status(self, pattern: str, timeout: float = RENDER_TIMEOUT) -> str:
        """Wait until the status line (in the browser) contains ``pattern``; returns its text."""
        return wait_for(
            lambda: (t := self.status_text()) and pattern in t and t,
            timeout,
            interval=0.1,
            what=lambda: f"the status line to say {pattern!r} (it says {self.status_text()!r})",
        )

    def field_value(self, label: str) -> str:
        """What the browser's field labelled ``label`` shows."""
        return self._input(label).input_value()

    def upload(self, label: str, path: Any) -> None:
        """Upload a file through the upload button labelled ``label``."""
        self.front()
        with self.page.expect_file_chooser() as chooser:
            self.click_text(label)
        chooser.value.set_files(str(path))

    def visible_text(self, text: str) -> bool:
        return self.page.get_by_text(text).first.is_visible()


# --- fixtures -------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Headless Debian chromium with software WebGL2 (SwiftShader), shared by the session."""
    if not CHROMIUM.exists():
        msg = f"{CHROMIUM} is missing: install Debian's chromium package to run the browser tests"
        if in_ci():
            pytest.fail(msg)
        pytest.skip(msg)
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
    except Exception as exc:
        pw.stop()
        pytest.fail(f"chromium did not start: {exc}")
    try:
        probe = b.new_page()
        renderer = probe.evaluate(_WEBGL_PROBE)
        probe.close()
        if not renderer:
            pytest.fail(f"{CHROMIUM} has no WebGL2 with {CHROMIUM_ARGS}: the editor cannot render")
        log.warning("chromium WebGL2 renderer: %s", renderer)
        b.webgl_renderer = renderer  # type: ignore[attr-defined]
        yield b
    finally:
        b.close()
        pw.stop()


@pytest.fixture
def editor_app() -> Iterator[Any]:
    """A running editor on a free port of 127.0.0.1 (in this process).

    Its working folder is ``/`` so that the page tests can open the shared data and their own
    temporary files; ``test_security.py`` checks the confinement with a narrow root.
    """
    from smartshapes.editor.app import EditorApp

    app = EditorApp(host="127.0.0.1", port=0, root="/")
    app.start()
    try:
        yield app
    finally:
        app.stop()


def _open_tab(context: Any, app: Any, name: str) -> EditorPage:
    """A new tab of ``context`` on ``app``: connected, its session built, camera and picture there."""
    before = set(app.clients())
    global _FRONT
    page = context.new_page()
    page.set_default_timeout(30_000)
    page.bring_to_front()
    _FRONT = page
    # under SwiftShader on a loaded 2-core machine a second tab can take minutes to connect
    page.goto(app.url, timeout=3 * RENDER_TIMEOUT * 1000)
    page.wait_for_function(
        "() => document.querySelector('canvas') && !document.body.innerText.includes('Connecting')", timeout=3 * RENDER_TIMEOUT * 1000
    )
    new = wait_for(lambda: set(app.clients()) - before, 3 * RENDER_TIMEOUT, what="the browser to connect to the editor")
    helper = EditorPage(page, app, name, client_id=max(new))
    helper.extra_contexts = []
    wait_for(lambda: helper.session.ready.is_set(), RENDER_TIMEOUT, what="the tab's editor session")
    helper.wait_page_camera()
    helper.wait_for_picture(timeout=3 * RENDER_TIMEOUT)
    return helper


def open_editor(browser: Any, app: Any, name: str) -> tuple[Any, EditorPage]:
    """``(context, tab)``: ``app`` (started) open in a new browser context; close the context after."""
    context = browser.new_context(viewport=VIEWPORT)
    try:
        return context, _open_tab(context, app, name)
    except BaseException:
        context.close()
        raise


@pytest.fixture
def editor_page(browser: Any, editor_app: Any, request: pytest.FixtureRequest) -> Iterator[EditorPage]:
    """The editor open in a new tab: connected, camera reported and the first picture rendered."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    context, helper = open_editor(browser, editor_app, name)
    helper.extra_contexts = []
    try:
        yield helper
    finally:
        for c in helper.extra_contexts:
            c.close()
        context.close()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Browser tests get a generous per-test timeout (first SwiftShader render is slow)."""
    for item in items:
        if item.get_closest_marker("browser") and not item.get_closest_marker("timeout"):
            item.add_marker(pytest.mark.timeout(240))
