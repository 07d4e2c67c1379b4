"""The playground end to end in a real headless Chromium (Selenium): the page loads, a real click
on the canvas sets a goal the robot reaches, setGoal through window.mipctlPlayground, a push is
recovered, robot mode shows the estimate, the screenshot shows the robot where state() says.

Skipped (with the reason) only where no Chromium and chromedriver binaries exist
(Debian: ``apt-get install chromium chromium-driver``).  ``MIPCTL_SCREENSHOT=path`` keeps the
screenshot (docs/figures/playground.png is made so)."""

import io
import math
import os
import shutil
import socket
import time

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(CHROMIUM is None or DRIVER is None,
                                reason="no chromium / chromedriver binary on this machine "
                                       "(Debian: apt-get install chromium chromium-driver)")
ROBOT = (0x1F, 0x5F, 0xBF)      # view.js ROBOT
ESTIMATE = (0xE0, 0x8A, 0x00)   # view.js ESTIMATE


@pytest.fixture(scope="module")
def page():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from mipctl.playground.notebook import start_background

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    srv = start_background(port)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1100,900", "--disable-dev-shm-usage"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.get(f"http://127.0.0.1:{port}/?speed=4&controller=posture")
    wait(driver, lambda s: s is not None and s["t"] > 0)
    yield driver
    driver.quit()
    srv.should_exit = True


def state(driver):
    return driver.execute_script("return window.mipctlPlayground.state()")


def wait(driver, pred, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        s = state(driver) if driver.execute_script("return !!window.mipctlPlayground") else None
        if pred(s):
            return s
        time.sleep(0.05)
    raise AssertionError(f"timed out; last state {s}")


def at(s, x, y, tol=0.02):
    return s["status"] == "ok" and math.hypot(s["state"][0] - x, s["state"][1] - y) < tol


def test_click_on_the_canvas_sets_a_goal_the_robot_reaches(page):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = page.find_element(By.ID, "top")
    px, py = page.execute_script("return window.mipctlPlayground.toScreen(0.4, 0.25)")
    w, h = canvas.size["width"], canvas.size["height"]   # (the offsets are from the element's centre)
    ActionChains(page).move_to_element_with_offset(canvas, int(px - w / 2), int(py - h / 2)).click().perform()
    s = wait(page, lambda s: abs(s["goal"][0] - 0.4) < 0.02 and abs(s["goal"][1] - 0.25) < 0.02, 15.0)
    s = wait(page, lambda s: at(s, s["goal"][0], s["goal"][1]))
    assert s["controller"] == "posture" and "goal=" in page.current_url


def test_api_goal_push_recovered_and_the_robot_where_state_says(page):
    page.execute_script("window.mipctlPlayground.setGoal(-0.2, 0.1, 1.0)")
    wait(page, lambda s: at(s, -0.2, 0.1) and abs(s["state"][2] - 1.0) < 0.05)
    page.execute_script("window.mipctlPlayground.push(1.5, 0)")
    wait(page, lambda s: abs(s["state"][3]) > 0.02, 3.0)          # it tipped
    s = wait(page, lambda s: at(s, -0.2, 0.1) and abs(s["state"][3]) < 0.005)   # and came back
    page.execute_script("window.mipctlPlayground.pause()")
    s = wait(page, lambda s: s["paused"], 15.0)
    time.sleep(0.2)   # a few animation frames drawn from the paused state
    s = state(page)
    from PIL import Image

    from selenium.webdriver.common.by import By

    png = page.find_element(By.ID, "top").screenshot_as_png
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20    # not blank: grid, trail, goal, robot
    px, py = page.execute_script("return window.mipctlPlayground.toScreen(arguments[0], arguments[1])",
                                 s["state"][0], s["state"][1])
    near = img[int(py) - 4:int(py) + 5, int(px) - 4:int(px) + 5]
    assert (np.abs(near - ROBOT).sum(axis=2) < 40).mean() > 0.5   # the body's colour where state() says
    far = img[:40, :40]
    assert (np.abs(far - ROBOT).sum(axis=2) < 40).mean() == 0
    page.execute_script("window.mipctlPlayground.resume()")


def test_robot_mode_shows_the_estimate(page):
    from PIL import Image

    from selenium.webdriver.common.by import By

    page.execute_script("window.mipctlPlayground.setRealism('robot')")
    s = wait(page, lambda s: s["realism"] == "robot" and s["estimate"] is not None and s["t"] > 0.5)
    assert len(s["estimate"]) == 7 and np.all(np.isfinite(s["estimate"]))
    assert s["estimate"] != s["state"]
    time.sleep(0.1)
    for view in ("tilt", "top"):   # the estimate drawn in both views
        img = np.asarray(Image.open(io.BytesIO(page.find_element(By.ID, view).screenshot_as_png)).convert("RGB"))
        assert (np.abs(img.astype(int) - ESTIMATE).sum(axis=2) < 40).sum() > 20, view
    if os.environ.get("MIPCTL_SCREENSHOT"):
        page.save_screenshot(os.environ["MIPCTL_SCREENSHOT"])


def test_a_bad_gain_is_shown_beside_its_field(page):
    from selenium.webdriver.common.by import By

    field = page.find_element(By.ID, "gain-v_max")
    field.clear()
    field.send_keys("-1")
    page.find_element(By.CSS_SELECTOR, "#gains button[type=submit]").click()
    end = time.monotonic() + 15
    while time.monotonic() < end and not page.find_element(By.ID, "err-v_max").text:
        time.sleep(0.05)
    assert "must be" in page.find_element(By.ID, "err-v_max").text
    assert "bad" in field.get_attribute("class")
    assert page.execute_script("return window.mipctlPlayground.config().gains.v_max") == 1.5   # not applied
