"""puma_view in a real browser: headless Chromium (Debian's chromium + chromium-driver) driven by
Selenium, on a short bag and on a live lockstep run of the real nodes. Skipped, with the reason,
where chromium or chromedriver is not installed (.ci/run installs both)."""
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

from ros_helpers import Probe, node_command, start_process, stop_process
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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def browser():
    pytest.importorskip("selenium")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                "--no-sandbox", "--window-size=1100,760"):
        options.add_argument(arg)
    options.binary_location = CHROMIUM
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.set_script_timeout(20)
    yield driver
    driver.quit()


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


def open_page(driver, url, timeout=20.0):
    """Load the page and wait until the view shows a time and a force."""
    driver.get(url)
    assert wait_for(lambda: re.fullmatch(r"[\d.]+", readout(driver)["force"] or ""), timeout), \
        readout(driver)
    time.sleep(1.0)   # the scene fades in


def canvas_image(driver) -> np.ndarray:
    """The 3D canvas (the largest one; the plots are canvases too) as an RGB array."""
    from PIL import Image

    canvas = driver.execute_script(
        "return Array.from(document.querySelectorAll('canvas'))"
        ".sort((a, b) => b.width * b.height - a.width * a.height)[0]")
    return np.asarray(Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB"), float)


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
    force_at = write_bag(tmp_path / "bag")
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
    finally:
        code, output = stop_process(view)
    assert code == 0, output


def click_option(driver, current, wanted, attempts=4):
    """Open the dropdown showing ``current`` and pick ``wanted`` (Mantine's Select): by mouse,
    else by keyboard; done once the panel's status shows the outcome."""
    from selenium.common.exceptions import WebDriverException
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    def answered():
        return wait_for(lambda: (readout(driver)["status"] or "").startswith(
            (f"law {wanted}", "refused")), 5.0)

    for _ in range(attempts):
        try:
            field = wait_for(lambda: driver.execute_script(
                "return Array.from(document.querySelectorAll('input:not([type=hidden])'))"
                ".filter(e => e.value === arguments[0])[0]", current), 10.0)
            ActionChains(driver).move_to_element(field).click().perform()
            option = wait_for(lambda: [o for o in driver.find_elements(
                By.CSS_SELECTOR, "[role=option]") if o.text == wanted], 3.0)
            if option:
                ActionChains(driver).move_to_element(option[0]).click().perform()
                if answered():
                    return
                # the click did not reach it (a busy page): the keyboard, from the field
                field.send_keys(Keys.ARROW_DOWN)
                for _ in range(20):
                    highlighted = driver.execute_script(
                        "var o = document.querySelector('[role=option][data-combobox-selected]');"
                        " return o && o.textContent")
                    if highlighted == wanted:
                        field.send_keys(Keys.ENTER)
                        break
                    field.send_keys(Keys.ARROW_DOWN)
                if answered():
                    return
        except WebDriverException:
            pass
        time.sleep(0.5)   # a panel animation was in the way
    raise AssertionError(f"could not pick {wanted!r} in the dropdown: {readout(driver)}")


def live_scenario(tmp_path):
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    sections["trajectory"]["ros__parameters"].update(duration=120.0)   # it presses until stopped
    sections["puma_sim"]["ros__parameters"]["duration"] = 121.0
    path = tmp_path / "live_line.yaml"
    path.write_text(yaml.safe_dump(sections))
    return path


def test_a_live_run_in_the_browser_and_the_law_switched_from_the_dropdown(
        tmp_path, ros_env, ros_domain, browser):
    """On 2 cores the four nodes and the software-rendered page share the CPU: a browser call
    takes seconds, a canvas screenshot ~10 s. The law is switched first, while the run is
    young; one picture comes after."""
    from std_msgs.msg import String

    from puma_force_control.ros_common import LATCHED_QOS

    probe = Probe(ros_domain)
    laws = []
    probe.node.create_subscription(String, "/force_controller/active_algorithm",
                                   lambda msg: laws.append(msg.data), LATCHED_QOS)
    launch = start_process(node_command("puma_launch") + [
        str(live_scenario(tmp_path)), "--view", "--view-port", str(free_port()),
        "--timeout", "120"], ros_env)
    try:
        found = wait_for(lambda: URL.search("".join(launch.output_lines)), 30.0)
        assert found, "".join(launch.output_lines)
        assert "[puma_view] puma_view: open" in "".join(launch.output_lines)
        open_page(browser, found.group(1))
        assert "from /puma_sim's parameters" in browser.page_source
        assert wait_for(lambda: laws[-1:] == ["admittance"], 10.0), laws
        click_option(browser, "admittance", "hybrid")
        assert wait_for(lambda: laws[-1:] == ["hybrid"], 10.0), (
            laws, readout(browser), "".join(launch.output_lines)[-3000:])
        assert wait_for(lambda: readout(browser)["law"] == "hybrid", 20.0), readout(browser)
        t_first = float(readout(browser)["time"])
        assert_drawn(canvas_image(browser))   # (that it moves: the bag test, the same drawing)
        assert float(readout(browser)["time"]) > t_first   # live
        if os.environ.get("PUMA_VIEW_SCREENSHOT"):   # the README's picture
            browser.save_screenshot(os.environ["PUMA_VIEW_SCREENSHOT"])
    finally:
        probe.close()
        code, output = stop_process(launch, timeout=20.0)
    assert "[puma_view]" in output and "node puma_view died" not in output, output
