"""puma_view in a real browser: headless Chromium (Debian's chromium + chromium-driver) driven by
Selenium, on a short bag and on a live lockstep run of the real nodes. Skipped, with the reason,
where chromium or chromedriver is not installed (.ci/run installs both)."""
import base64
import io
import os
import re
import shutil
import socket
import time

import numpy as np
import pytest
import yaml

from puma_force_control.paths import config_dir

from ros_helpers import node_command, start_process, stop_process
from view_bags import write_bag

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)")
URL = re.compile(r"puma_view: open (http://\S+)")
READOUT = ("return ['time', 'force', 'law', 'status'].map(k => {"
           "var e = document.getElementById('puma-view-' + k); return e && e.textContent})")
MS = 1_000_000
BAG_SECONDS = 120.0   # it plays on while a loaded machine takes its pictures


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


WIDTH, HEIGHT = 1100, 760     # the window (small: the software renderer's frames are costly)
FIT = (1400, 900)              # the window the panel must fit (issue 22)
SLOW = 180.0                   # s: a browser call on a loaded 2-core machine may take minutes


@pytest.fixture
def browser():
    pytest.importorskip("selenium")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--use-angle=swiftshader", "--use-gl=angle",
                "--enable-unsafe-swiftshader",
                "--no-sandbox", f"--window-size={WIDTH},{HEIGHT}"):
        options.add_argument(arg)
    options.binary_location = CHROMIUM
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.command_executor.client_config.timeout = 2 * SLOW   # one command on a busy page
    driver.set_script_timeout(SLOW)
    driver.set_page_load_timeout(SLOW)
    yield driver
    driver.quit()


def until(driver, condition, timeout=SLOW, message=""):
    """condition(driver)'s first true value, polled (WebDriverWait; a call that fails because the
    page is still building is tried again)."""
    from selenium.common.exceptions import WebDriverException
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.5,
                         ignored_exceptions=(WebDriverException,)).until(
        condition, message or getattr(condition, "__name__", ""))


def wait_for(predicate, timeout, period=0.2):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return predicate()


def readout(driver) -> dict:
    return dict(zip(("time", "force", "law", "status"), driver.execute_script(READOUT)))


def open_page(driver, url, timeout=SLOW):
    """Load the page and wait until the view shows a time and a force."""
    driver.get(url)
    until(driver, lambda d: re.fullmatch(r"[\d.]+", readout(d)["force"] or ""), timeout,
          "the page shows no force")
    time.sleep(1.0)   # the scene fades in


# the input of a labelled field (viser's Mantine inputs carry their label)
LABELLED = ("return Array.from(document.querySelectorAll('input')).find(e => e.labels && "
            "e.labels[0] && e.labels[0].textContent.trim() === arguments[0])")
# the thumb of the slider in the row labelled arguments[0]
THUMB = ("var l = Array.from(document.querySelectorAll('label')).find(e => "
         "e.textContent.trim() === arguments[0]); var row = l;"
         "while (row && !row.querySelector('[role=slider]')) row = row.parentElement;"
         "return row && row.querySelector('[role=slider]')")


# the drawn option (Mantine's Select puts its open list in a portal) whose text is arguments[0]
OPTION = ("return Array.from(document.querySelectorAll('[role=option]')).find(e => "
          "e.textContent.trim() === arguments[0] && e.getClientRects().length > 0)")


def element(driver, script, *args, timeout=SLOW):
    return until(driver, lambda d: d.execute_script(script, *args), timeout,
                 f"no element for {args}")


def button(driver, label, timeout=SLOW):
    from selenium.webdriver.common.by import By

    return until(driver, lambda d: [b for b in d.find_elements(By.TAG_NAME, "button")
                                    if b.text.strip() == label], timeout,
                 f"no button {label!r}")[0]


def page_size(driver, width, height):
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})


def bottom_of_plots(driver) -> tuple:
    """(the lowest plot's bottom edge, the page's height) in px in a FIT page (its own size, not
    the window's): the plots are the canvases of the panel (the 3D canvas is the widest)."""
    page_size(driver, *FIT)
    time.sleep(1.0)   # the panel lays itself out again
    return tuple(driver.execute_script(
        "var c = Array.from(document.querySelectorAll('canvas')).sort((a, b) => "
        "b.width * b.height - a.width * a.height).slice(1);"
        "return [Math.max(...c.map(e => e.getBoundingClientRect().bottom)), "
        "window.innerHeight]"))


def canvas_image(driver) -> np.ndarray:
    """The 3D canvas (the largest one; the plots are canvases too) as an RGB array, pictured by
    DevTools' Page.captureScreenshot (selenium's element screenshot gives a loaded renderer
    chromedriver's fixed 10 s for a frame, which a live page beside two busy processes missed
    for minutes)."""
    from PIL import Image

    x, y, width, height = until(driver, lambda d: d.execute_script(
        "var c = Array.from(document.querySelectorAll('canvas')).sort((a, b) => "
        "b.width * b.height - a.width * a.height)[0]; var r = c && c.getBoundingClientRect();"
        "return r && [r.left, r.top, r.width, r.height]"), message="no 3D canvas")
    shot = driver.execute_cdp_cmd("Page.captureScreenshot", {"format": "png", "clip": {
        "x": x, "y": y, "width": width, "height": height, "scale": 1}})
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(shot["data"]))).convert("RGB"),
                      float)


def assert_drawn(image):
    """Not blank: the arm, the wall and the grid on white."""
    assert image.std() > 10.0 and (image.sum(axis=2) < 600).mean() > 0.02


def assert_drawn_and_moving(first, second):
    assert_drawn(first)
    assert_drawn(second)
    assert first.shape == second.shape
    assert np.abs(first - second).max(axis=2).__gt__(30).mean() > 1e-4   # the arm moved


def start_view(args, env, timeout=30.0):
    proc = start_process(node_command("puma_view") + args, env)
    found = wait_for(lambda: URL.search("".join(proc.output_lines)), timeout)
    assert found, "".join(proc.output_lines)
    return proc, found.group(1)


def test_a_bag_in_the_browser_the_arm_moves_and_the_force_shown_is_the_bags(
        tmp_path, ros_env, browser):
    """Also: the plots fit a 1400 x 900 window, a bag played to its end offers Replay, and
    SIGINT stops the view."""
    from selenium.webdriver.common.keys import Keys

    force_at = write_bag(tmp_path / "bag", seconds=BAG_SECONDS)
    view, url = start_view(["--bag", str(tmp_path / "bag"), "--ros-args", "-p",
                            f"port:={free_port()}"], ros_env)
    try:
        open_page(browser, url)
        first = canvas_image(browser)
        shown = readout(browser)
        time.sleep(1.0)
        second = canvas_image(browser)
        later = readout(browser)
        assert_drawn_and_moving(first, second)
        for values in (shown, later):
            t = float(values["time"])
            # the force shown is the bag's at the time shown (its sample at or before it; the
            # time is shown to 1 ms, so within 0.5 ms of a sample either neighbour is right)
            expected = {force_at(np.floor((t + dt) * 50.0) / 50.0) for dt in (-5e-4, 5e-4)}
            assert any(float(values["force"]) == pytest.approx(f, abs=0.006)
                       for f in expected), (values, expected)
        assert float(later["time"]) > float(shown["time"])   # it plays
        page = browser.page_source
        assert "assumed: no simulator parameters recorded with the bag" in page
        assert "Timeline" in page
        bottom, height = bottom_of_plots(browser)
        assert bottom <= height, (bottom, height)   # the error plot is not cut off
        # to the end (the slider's End key), where it offers Replay, which plays it again
        element(browser, THUMB, "time (s)").send_keys(Keys.END)
        replay = button(browser, "Replay")
        assert float(readout(browser)["time"]) == pytest.approx(BAG_SECONDS, abs=0.05)
        replay.click()
        until(browser, lambda d: float(readout(d)["time"]) < BAG_SECONDS - 1.0,
              message="no replay")
    finally:
        code, output = stop_process(view, timeout=30.0)
    assert code == 0, output


def live_scenario(tmp_path, duration=120.0):
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    sections["trajectory"]["ros__parameters"].update(duration=duration)
    sections["puma_sim"]["ros__parameters"]["duration"] = duration + 1.0
    path = tmp_path / "live_line.yaml"
    path.write_text(yaml.safe_dump(sections))
    return path


def param_get(env, name) -> str:
    """The controller's parameter as `puma_ros param get` prints it (its own process)."""
    import subprocess

    out = subprocess.run(node_command("puma_ros") + ["param", "get", "force_controller", name],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout.strip().rsplit(" ", 1)[-1]


def pick_law(driver, wanted):
    """Pick ``wanted`` in the law dropdown (Mantine's Select) with the mouse, as a person does:
    a click on the field opens its list, a click on the option picks it; a try that fails (the
    page still drawing, a click another element would receive) is tried again, and the last
    failures are named."""
    from selenium.common.exceptions import TimeoutException, WebDriverException

    failures = []

    def shown():   # the option as drawn (one browser call: a busy page answers each slowly)
        return driver.execute_script(OPTION, wanted)

    def pick(d):
        try:
            if not shown():   # open it (a click on the field opens its list: it is searchable)
                element(d, LABELLED, "law").click()
            option = wait_for(shown, SLOW / 3)   # a busy page draws the list late
            if option:
                option.click()
                return True
        except WebDriverException as exc:
            failures.append(f"{type(exc).__name__}: {exc.msg}")
        return False

    try:
        until(driver, pick, 2 * SLOW)
    except TimeoutException:
        raise AssertionError(f"could not pick {wanted!r} in the law dropdown: "
                             f"{failures[-3:]}") from None


def test_a_live_run_in_the_browser_the_law_and_a_gain_set_from_the_page(
        tmp_path, ros_env, browser):
    """The law picked in its dropdown with the mouse, then a gain of the new law moved one step
    on its logarithmic slider (the keyboard, on the focused thumb); each acknowledged on the
    page and seen from outside by `puma_ros param get`. On 2 cores the four nodes and the
    software-rendered page share the CPU: a browser call can take seconds, so every wait is
    generous. It presses until stopped (explicit_force holds F_D as admittance does)."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    from puma_force_control.view.scene import LOG_STEP, from_decades

    launch = start_process(node_command("puma_launch") + [
        str(live_scenario(tmp_path)), "--view", "--view-port", str(free_port()),
        "--timeout", "900", "--no-view-wait"], ros_env)
    try:
        found = wait_for(lambda: URL.search("".join(launch.output_lines)), SLOW)
        assert found, "".join(launch.output_lines)
        assert "[puma_view] puma_view: open" in "".join(launch.output_lines)
        open_page(browser, found.group(1))
        until(browser, lambda d: readout(d)["law"] == "admittance", message="law")
        assert "from /puma_sim's parameters" in browser.page_source
        pick_law(browser, "explicit_force")
        # the page says done once the panel shows the new law's gains
        until(browser, lambda d: readout(d)["status"] == "law explicit_force: done",
              message=f"the page did not acknowledge the law: {readout(browser)}")
        assert param_get(ros_env, "algorithm") == "explicit_force"
        until(browser, lambda d: readout(d)["law"] == "explicit_force",
              message=f"the controller's report of the law: {readout(browser)}")
        element(browser, THUMB, "log10 integral_limit")   # explicit_force's own gain is shown
        kp = from_decades(round(np.log10(1.0), 2) + LOG_STEP)   # one step up from its 1.0
        # focused from the page, the key through the browser's input (a person's arrow key)
        browser.execute_script("arguments[0].focus()", element(browser, THUMB, "log10 kp"))
        ActionChains(browser).send_keys(Keys.ARROW_RIGHT).perform()
        until(browser, lambda d: readout(d)["status"] == f"explicit_force.kp = {kp:g}: done",
              message=f"the page did not acknowledge kp {kp:g}: {readout(browser)}")
        assert float(param_get(ros_env, "explicit_force.kp")) == pytest.approx(kp)
        t_first = float(readout(browser)["time"])
        assert_drawn(canvas_image(browser))   # (that it moves: the bag test, the same drawing)
        assert float(readout(browser)["time"]) > t_first   # live
        print("live: the plots' bottom, the page's height:", bottom_of_plots(browser))
        if os.environ.get("PUMA_VIEW_SCREENSHOT"):   # the README's picture
            browser.save_screenshot(os.environ["PUMA_VIEW_SCREENSHOT"])
    finally:
        code, output = stop_process(launch, timeout=60.0)
    assert "[puma_view]" in output and "node puma_view died" not in output, output


def test_after_the_task_the_view_keeps_the_whole_run_with_a_timeline(
        tmp_path, ros_env, browser):
    """puma_launch --view --view-wait: the run starts once the browser watches; after the task
    the launcher stops the nodes but the view, and a browser that opens the page then sees the
    whole run (the time slider from 0 to its end), scrubs it back to its start and plays it
    through to its end again; Ctrl-C ends it, exit 0. (The run is 2 s: a replay lasts 2 s of
    wall time, shorter than one browser call on a loaded machine, so the test checks where the
    play starts and where it ends, not a moment in between; the bag test checks Replay.)"""
    from selenium.webdriver.common.keys import Keys

    launch = start_process(node_command("puma_launch") + [
        str(live_scenario(tmp_path, duration=2.0)), "--view", "--view-port", str(free_port()),
        "--timeout", "900", "--view-wait"], ros_env)
    try:
        found = wait_for(lambda: URL.search("".join(launch.output_lines)), SLOW)
        assert found, "".join(launch.output_lines)
        assert wait_for(lambda: "waiting for puma_view" in "".join(launch.output_lines), 30.0)
        assert "started puma_sim" not in "".join(launch.output_lines)   # not before a browser
        browser.get(found.group(1))
        assert wait_for(lambda: "keeps running" in "".join(launch.output_lines), 600.0), \
            "".join(launch.output_lines)[-3000:]
        out = "".join(launch.output_lines)
        assert out.index("a browser is watching") < out.index("started puma_sim")
        open_page(browser, found.group(1))   # a browser that comes after the run
        assert "the task is done" in browser.page_source and "Timeline" in browser.page_source
        slider = element(browser, THUMB, "time (s)")
        start, end = (float(slider.get_attribute(k)) for k in ("aria-valuemin", "aria-valuemax"))
        assert start < 0.1 and end >= 2.0, (start, end)   # the whole run
        assert float(readout(browser)["time"]) == pytest.approx(end, abs=1e-3)   # drawn whole
        button(browser, "Replay")   # offered at the end
        slider.send_keys(Keys.HOME)   # scrubbed back: paused at the start, so it stays there
        until(browser, lambda d: float(readout(d)["time"]) < start + 1e-3,
              message=f"the slider did not seek: {readout(browser)}")
        button(browser, "Play").click()
        until(browser, lambda d: float(readout(d)["time"]) == pytest.approx(end, abs=1e-3),
              message=f"it did not play to the end: {readout(browser)}")
        button(browser, "Replay")   # and offers Replay there again
        assert float(readout(browser)["force"]) >= 0.0
    finally:
        code, output = stop_process(launch, timeout=60.0)
    assert code == 0, output
    assert "task done" in output and "node puma_view died" not in output, output
