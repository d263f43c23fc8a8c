"""A real browser for the tests: headless Chromium (Debian's ``chromium``)
driven by Playwright for Python, WebGL2 through SwiftShader.

Tests that need it take the ``browser`` fixture (conftest.py) and skip, with
the reason, when no Chromium or no Playwright is installed. ``.ci/run``
installs Chromium first, so CI runs them. Locally:
``apt-get install -y chromium`` and ``pip install '.[test]'``.
"""

from __future__ import annotations

import base64
import os
import shutil

import numpy as np

#: Playwright's own browser download is not reachable here: the system one.
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

#: JavaScript that reads a WebGL2 canvas back as base64 RGBA8, rows top-down
#: (call after the frame is drawn; the context needs preserveDrawingBuffer
#: or a read in the same task as the draw).
READ_CANVAS = """(selector) => {
  const canvas = document.querySelector(selector);
  const gl = canvas.getContext('webgl2');
  const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const row = w * 4, flipped = new Uint8Array(px.length);
  for (let y = 0; y < h; y++) flipped.set(px.subarray((h - 1 - y) * row, (h - y) * row), y * row);
  let s = '';
  for (let i = 0; i < flipped.length; i += 0x8000) s += String.fromCharCode.apply(null, flipped.subarray(i, i + 0x8000));
  return [w, h, btoa(s)];
}"""


def available() -> str | None:
    """None when a browser can run, else why not (for pytest.skip)."""
    if not os.path.exists(CHROMIUM):
        return f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (pip install '.[test]')"
    return None


def launch():
    """(playwright, browser): the caller closes both."""
    from playwright.sync_api import sync_playwright

    p = sync_playwright().start()
    return p, p.chromium.launch(executable_path=CHROMIUM, args=ARGS)


def open_page(browser, url: str, *, width: int = 800, height: int = 600, timeout_ms: int = 60000):
    """A page at ``url`` once it has set ``document.documentElement.dataset.ready
    = "1"``; page errors raise (collected in ``page.toonbake_errors``)."""
    page = browser.new_page(viewport={"width": width, "height": height})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.toonbake_errors = errors
    page.goto(url)
    page.wait_for_function(
        "document.documentElement.dataset.ready === '1' || window.__toonbakeError", timeout=timeout_ms
    )
    failure = page.evaluate("window.__toonbakeError || null")
    if failure or errors:
        raise RuntimeError(f"page failed: {failure or errors}")
    return page


def canvas_pixels(page, selector: str = "canvas") -> np.ndarray:
    """(H, W, 4) uint8 of a WebGL2 canvas, rows top-down."""
    w, h, data = page.evaluate(READ_CANVAS, selector)
    return np.frombuffer(base64.b64decode(data), np.uint8).reshape(h, w, 4)


def serve(directory):
    """A context manager: a loopback http server (127.0.0.1, a free port) on
    ``directory`` for pages whose module scripts file:// would block; yields
    its URL and stops the server after."""
    import contextlib
    import functools
    import http.server
    import threading

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    @contextlib.contextmanager
    def running():
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(directory)))
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            yield f"http://127.0.0.1:{server.server_address[1]}"
        finally:
            server.shutdown()
            server.server_close()
            thread.join()

    return running()
