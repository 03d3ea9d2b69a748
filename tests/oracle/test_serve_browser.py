"""`rdsr-infer serve` in a real browser: Debian's headless Chromium driven
by selenium through Debian's chromedriver (no browser download). It loads
the page, draws strokes with pointer events, waits for the mesh and checks
that the viewer shows it and that `/api/reconstruct` was called; the
screenshots are saved under target/browser/. Where the browser cannot
start, the test says so and skips."""

import math
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from conftest import BIN, ROOT

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
ARTEFACTS = ROOT / "target" / "browser"


def start_server(*args):
    """Starts the server on an ephemeral loopback port; returns (process, url)."""
    p = subprocess.Popen(
        [str(BIN / "rdsr-infer"), "serve", "--addr", "127.0.0.1:0", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = p.stdout.readline()
    m = re.search(r"listening on (http://\S+/)", line)
    if not m:
        p.kill()
        raise AssertionError(f"no address from the server: {line!r} {p.stderr.read()}")
    return p, m.group(1)


@pytest.fixture
def browser():
    if not Path(CHROMIUM).exists() or not Path(CHROMEDRIVER).exists():
        pytest.skip(f"no browser: {CHROMIUM} or {CHROMEDRIVER} missing (apt-get install chromium chromium-driver)")
    from selenium import webdriver
    from selenium.common.exceptions import WebDriverException
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="rdsr-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in [
        "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}", "--window-size=1400,900",
    ]:
        opts.add_argument(flag)
    try:
        driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    except WebDriverException as e:
        shutil.rmtree(profile, ignore_errors=True)
        pytest.skip(f"the browser did not start: {str(e).splitlines()[0]}")
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def densify(points, step=6.0):
    """The polyline through `points` with a point every `step` pixels."""
    out = [points[0]]
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        n = max(1, int(math.hypot(x1 - x0, y1 - y0) / step))
        out += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(1, n + 1)]
    return out


# A dog's outline, side view, in pixels from the canvas centre (y down), closed.
DOG = densify([
    (-120, -40), (100, -40), (130, -95), (190, -95), (205, -62), (150, -50), (132, -20), (132, 40), (124, 125),
    (98, 125), (95, 52), (-78, 52), (-84, 125), (-110, 125), (-122, 40), (-150, -5), (-185, -52), (-128, -32),
    (-120, -40),
])


def draw(driver, canvas, points):
    """One stroke with pointer events: down at the first point, moves, up."""
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput
    from selenium.webdriver.common.actions import interaction

    pen = PointerInput(interaction.POINTER_MOUSE, "pen")
    actions = ActionBuilder(driver, mouse=pen, duration=10)
    x0, y0 = points[0]
    actions.pointer_action.move_to(canvas, int(x0), int(y0)).pointer_down()
    for x, y in points[1:]:
        actions.pointer_action.move_to(canvas, int(x), int(y))
    actions.pointer_action.pointer_up()
    actions.perform()


def draw_and_check(driver, url, name, wait_s):
    driver.get(url)
    driver.set_script_timeout(wait_s)
    deadline = time.time() + 20
    while not driver.execute_script("return window.rdsr && window.rdsr.ready === true"):
        assert time.time() < deadline, "the page never read /api/info"
        time.sleep(0.1)
    canvas = driver.find_element("id", "sketch")
    # A four-legged animal in one closed stroke, then a line inside it
    # (the drawing as it is when the last stroke ends is reconstructed).
    draw(driver, canvas, DOG)
    draw(driver, canvas, [(95, 45), (105, 0)])
    deadline = time.time() + wait_s
    while driver.execute_script("return window.rdsr.answered") < 1:
        err = driver.execute_script("return window.rdsr.lastError")
        assert err is None, f"the page shows an error: {err}"
        assert time.time() < deadline, f"no mesh within {wait_s} s: {driver.find_element('id', 'status').text}"
        time.sleep(0.2)
    # The answer checked below is that of the whole drawing (the last stroke's request).
    settled(driver, wait_s)
    assert driver.execute_script("return window.rdsr.lastError") is None
    calls = driver.execute_script(
        "return performance.getEntriesByType('resource').filter(e => e.name.includes('/api/reconstruct')).length"
    )
    assert calls >= 1, "the page never called /api/reconstruct"
    info = driver.execute_script("return window.rdsr.lastInfo")
    assert info["vertices"] > 100 and info["faces"] > 100, info
    coverage = driver.execute_script("return window.rdsr.viewerCoverage()")
    assert coverage > 0.02, f"the viewer shows {coverage:.4f} of its pixels off the background"
    sil = driver.execute_script("return document.getElementById('img-silhouette').naturalWidth")
    assert sil == 128, "the derived silhouette is not shown"
    status = driver.find_element("id", "status").text
    assert re.search(r"in \d+ ms", status), status
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTEFACTS / f"serve-{name}.png"
    driver.save_screenshot(str(shot))
    # The side camera still shows the mesh.
    driver.find_element("id", "cam-side").click()
    assert driver.execute_script("return window.rdsr.viewerCoverage()") > 0.005
    print(f"{name}: {info['vertices']} vertices, viewer coverage {coverage:.3f}, {status}; screenshot {shot}")
    return info


def settled(driver, wait_s):
    """Waits until no request is pending (the debounce included); returns the answers so far."""
    deadline = time.time() + wait_s
    while True:
        time.sleep(0.4)
        r = driver.execute_script("return [window.rdsr.requests, window.rdsr.answered, window.rdsr.lastError]")
        if r[0] == r[1] or r[2]:
            return r[1]
        assert time.time() < deadline, f"requests still pending after {wait_s} s"


def wait_answered(driver, n, wait_s):
    deadline = time.time() + wait_s
    while driver.execute_script("return window.rdsr.answered") < n:
        assert time.time() < deadline, f"no answer {n} within {wait_s} s: {driver.find_element('id', 'status').text}"
        time.sleep(0.2)


def test_page_draws_and_shows_the_inflation(browser):
    server, url = start_server("--method", "inflate")
    try:
        info = draw_and_check(browser, url, "inflate", 30)
        assert info["method"] == "inflate"
        # Undo takes the last stroke away and reconstructs again.
        n = settled(browser, 30)
        browser.find_element("id", "undo").click()
        wait_answered(browser, n + 1, 30)
        # An uploaded file goes through the same path (a dataset sketch: light on dark).
        n = settled(browser, 30)
        sketch = ROOT / "infer" / "tests" / "data" / "fourleg-dachshund_l0_v00.sketch.png"
        browser.find_element("id", "upload").send_keys(str(sketch))
        wait_answered(browser, n + 1, 30)
        assert browser.execute_script("return window.rdsr.lastInfo.vertices") > 100
        assert browser.execute_script("return window.rdsr.lastError") is None
        assert browser.execute_script("return window.rdsr.viewerCoverage()") > 0.005
        # A blank canvas after Clear sends nothing; a drawing of one open line is an error in words.
        browser.find_element("id", "clear").click()
        draw(browser, browser.find_element("id", "sketch"), [(-100, 0), (100, 0)])
        deadline = time.time() + 30
        while not browser.execute_script("return window.rdsr.lastError"):
            assert time.time() < deadline, "no error shown for strokes that enclose nothing"
            time.sleep(0.2)
        status = browser.find_element("id", "status").text
        assert "422" in status and "enclose nothing" in status, status
    finally:
        server.kill()


def test_page_draws_and_shows_the_shipped_model(browser):
    server, url = start_server("--model", ROOT / "models" / "fourleg-cpu")
    try:
        info = draw_and_check(browser, url, "fourleg-cpu", 90)
        assert info["method"] == "sdnet" and info["refine_steps"] > 0, info
        sr = browser.execute_script("return document.getElementById('img-sr').naturalWidth")
        assert sr > 0, "SR-Net's sketch of the mesh is not shown"
    finally:
        server.kill()
