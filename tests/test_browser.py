import numpy as np
from browser import canvas_pixels, open_page


def test_webgl2_renders_a_colour(browser, tmp_path):
    page_html = """<!doctype html><canvas width=64 height=32></canvas><script>
    const gl = document.querySelector('canvas').getContext('webgl2', {preserveDrawingBuffer: true});
    gl.clearColor(1, 0.5, 0.25, 1); gl.clear(gl.COLOR_BUFFER_BIT);
    document.documentElement.dataset.ready = '1';</script>"""
    (tmp_path / "p.html").write_text(page_html)
    page = open_page(browser, (tmp_path / "p.html").as_uri())
    px = canvas_pixels(page)
    assert px.shape == (32, 64, 4) and np.all(np.abs(px[0, 0].astype(int) - [255, 128, 64, 255]) <= 1)
