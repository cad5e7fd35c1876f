"""The teacher's console in a real headless browser (Debian's chromium driven by Selenium), against sim_node in
realtime, teleop_node and web_console_node in this process: the page draws the course, the boats move in it, the
phase and the summed reward show, a held ArrowLeft turns the teacher boat counter-clockwise in the sim for longer
than one key press would (the page repeats a held key), several pages follow at once, and closing the pages stops
no node."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
import http.client
import json
import math
import os
from pathlib import Path
import threading
import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import stamp_ns
from sail_common.messages import yaw_of_quaternion
from sail_common.qos import COMMAND, LATCHED, SENSOR
from sail_sim.nodes.sim_node import SimNode
from sail_teleop.core.keys import HOLD_TIMEOUT_S
from sail_teleop.nodes.teleop_node import TeleopNode
from sail_teleop.nodes.web_console_node import WebConsoleNode

os.environ["SE_AVOID_STATS"] = "true"  # Selenium's manager sends no statistics; the driver's path is given below
from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.keys import Keys
from std_msgs.msg import Float64MultiArray, String

NS = f"/web_console_browser_{os.getpid()}"  # a namespace of this test run's own
CHROMIUM = "/usr/bin/chromium"  # Debian's chromium and chromium-driver (make setup installs them)
CHROMEDRIVER = "/usr/bin/chromedriver"
TIMEOUT_S = 30.0
WATER, TARGET, CURRENT = [208, 235, 255], [178, 242, 187], [252, 196, 25]  # the page's colours
TURN_DEG = 60.0  # more than one press holds a turn (HOLD_TIMEOUT_S at 40 deg/s: 28 deg): the repeats must come


def wait_for(predicate, what: str, timeout_s: float = TIMEOUT_S):
    """Poll ``predicate`` until it returns something true (returned); fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


@dataclass
class Graph:
    """sim_node (realtime), teleop_node and web_console_node on one executor spinning in a thread, with a probe
    that collects the teacher's odom and commands and publishes the agent's phase and summed reward."""

    sim: SimNode
    teleop: TeleopNode
    console: WebConsoleNode
    probe: Node
    odom: list = field(default_factory=list)  # (frame stamp ns, x, y, yaw, yaw rate) of the teacher
    commands: list = field(default_factory=list)

    def state(self) -> dict:
        connection = http.client.HTTPConnection("127.0.0.1", self.console.server.port, timeout=10.0)
        connection.request("GET", "/state")
        body = connection.getresponse().read()
        connection.close()
        return json.loads(body)


def on_odom(graph: Graph, msg: Odometry) -> None:
    p = msg.pose.pose.position
    graph.odom.append((stamp_ns(msg.header.stamp), p.x, p.y, yaw_of_quaternion(msg.pose.pose.orientation),
                       msg.twist.twist.angular.z))


@pytest.fixture
def graph(ros_context) -> Iterator[Graph]:
    executor = SingleThreadedExecutor(context=ros_context)
    sim = SimNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("boats", value=["teacher", "robot1"]),
        Parameter("contact_resets_to_start", value=True)])  # a boat at the shore restarts: the boats keep moving
    teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("cmd_vel_topic", value="teacher/cmd_vel")])
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=[Parameter("port", value=0)])
    probe = Node("web_console_browser_probe", context=ros_context, namespace=NS)
    g = Graph(sim, teleop, console, probe)
    probe.create_subscription(Odometry, "teacher/odom", lambda m: on_odom(g, m), SENSOR)
    probe.create_subscription(TwistStamped, "teacher/cmd_vel", g.commands.append, COMMAND)
    for node in (sim, teleop, console, probe):
        executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, name="web_console_test_spin", daemon=True)
    spinner.start()
    try:
        yield g
    finally:
        executor.shutdown(timeout_sec=10.0)
        spinner.join(timeout=10.0)


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[webdriver.Chrome]:
    for path in (CHROMIUM, CHROMEDRIVER):
        assert Path(path).is_file(), f"{path} missing: make setup installs Debian's chromium and chromium-driver"
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-extensions", "--disable-default-apps", "--no-first-run", "--no-default-browser-check",
                "--window-size=1280,900", f"--user-data-dir={tmp_path / 'chromium'}",
                # The page's key repeat is a timer: a busy machine must not make Chromium throttle it.
                "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                "--disable-backgrounding-occluded-windows",
                # Only this machine is reachable: no other name resolves, anything not on loopback goes nowhere.
                "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1",
                "--proxy-server=127.0.0.1:9"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER, log_output=str(tmp_path / "chromedriver.log")),
                              options=options)
    driver.set_page_load_timeout(TIMEOUT_S)
    try:
        yield driver
    finally:
        driver.quit()


def page_status(driver) -> dict:
    """The JSON the page keeps in its #status element."""
    return json.loads(driver.execute_script("return document.getElementById('status').textContent") or "{}")


def wait_status(driver, condition, what: str) -> dict:
    def check():
        status = page_status(driver)
        return status if status and condition(status) else None

    return wait_for(check, f"the page: {what}")


def drawn(status: dict) -> bool:
    boats = status.get("boats", {})
    return (status["connected"] and status["course_drawn"] and set(boats) == {"teacher", "robot1"}
            and all(b["x"] is not None for b in boats.values()))


def pixel(driver, x: float, y: float) -> list[int]:
    return driver.execute_script("return window.sailConsole.pixelAt(arguments[0], arguments[1])", x, y)[:3]


def check_course_and_boats(driver, graph: Graph) -> None:
    first = wait_status(driver, drawn, "the course drawn, both boats placed")
    assert pixel(driver, -60.0, 25.0) == WATER  # open water, away from the targets and the boats' paths
    assert pixel(driver, 70.0, 10.0) == CURRENT  # east: the teacher's current target
    assert pixel(driver, -70.0, 10.0) == TARGET
    assert first["boats"]["teacher"]["target"] == "east"

    def moved(status):
        return all((status["boats"][b]["x"], status["boats"][b]["y"]) != (first["boats"][b]["x"],
                                                                         first["boats"][b]["y"])
                   and status["boats"][b]["track_points"] > 0 for b in ("teacher", "robot1"))

    wait_status(driver, moved, "both boats moved")
    phase = graph.probe.create_publisher(String, "sail_agent/phase", LATCHED)
    phase.publish(String(data="teach"))
    rewards = graph.probe.create_publisher(Float64MultiArray, "sail_agent/summed_reward", LATCHED)
    wait_for(lambda: rewards.get_subscription_count() >= 1, "the console's summed-reward subscription")
    rewards.publish(Float64MultiArray(data=[1000.0, -1200.0]))
    wait_status(driver, lambda s: s["rewards"] == 1, "the first summed-reward row")
    rewards.publish(Float64MultiArray(data=[2000.0, -300.0]))
    wait_status(driver, lambda s: s["phase"] == "teach" and s["rewards"] == 2, "the phase and two reward rows")


def ccw_turn_deg(odom: list, frame_ns: int) -> float:
    """Degrees the teacher's heading turned counter-clockwise in consecutive frames under a positive yaw rate,
    after ``frame_ns`` (frames a reset puts it back are left out)."""
    turned = 0.0
    rows = [r for r in odom if r[0] > frame_ns]
    for (t0, x0, y0, yaw0, _), (t1, x1, y1, yaw1, rate1) in zip(rows, rows[1:], strict=False):
        if rate1 > 0.0 and t1 > t0 and math.hypot(x1 - x0, y1 - y0) < 5.0:
            turned += math.degrees(math.remainder(yaw1 - yaw0, math.tau))
    return turned


def check_held_left_turns_the_teacher(driver, graph: Graph) -> None:
    wait_for(lambda: graph.console.key_publisher.get_subscription_count() >= 1, "teleop's key subscription")
    turn_rate = graph.teleop.keys.turn_rate_radps
    before = page_status(driver)["keys_sent"]
    pressed_ns = wait_for(lambda: graph.odom, "the teacher's odom")[-1][0]
    ActionChains(driver).key_down(Keys.ARROW_LEFT).perform()
    try:
        wait_for(lambda: ccw_turn_deg(graph.odom, pressed_ns) >= TURN_DEG,
                 f"the teacher boat to turn {TURN_DEG} deg counter-clockwise in the sim")
    finally:
        ActionChains(driver).key_up(Keys.ARROW_LEFT).perform()
    assert TURN_DEG > math.degrees(turn_rate) * HOLD_TIMEOUT_S  # one press alone could not have done it
    rates = {round(r[4], 9) for r in graph.odom if r[0] > pressed_ns}
    assert rates <= {0.0, round(turn_rate, 9)}  # a full left turn (the world's turn rate) or none
    status = page_status(driver)
    assert status["keys_sent"] - before >= 2 and status["last_key"] == "left"  # the press and its repeats
    released_ns = graph.odom[-1][0]
    wait_for(lambda: any(r[0] > released_ns and r[4] == 0.0 for r in graph.odom), "the turn to end after release")


def check_several_pages(driver, graph: Graph) -> None:
    first = driver.current_window_handle
    driver.switch_to.new_window("tab")
    driver.get(graph.console.url)
    wait_status(driver, drawn, "a second page drawn")
    driver.close()  # the second page closes; the first follows on
    driver.switch_to.window(first)
    seen = page_status(driver)["messages"]
    wait_status(driver, lambda s: s["messages"] > seen + 2, "the first page still receiving")


def stream_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if "process_request" in t.name]


def test_the_console_in_a_browser(graph: Graph, browser):
    browser.get(graph.console.url)
    check_course_and_boats(browser, graph)
    check_held_left_turns_the_teacher(browser, graph)
    check_several_pages(browser, graph)
    browser.quit()  # every page closes
    wait_for(lambda: not stream_threads(), "the pages' streams to end")
    frames, commands = len(graph.odom), len(graph.commands)
    frame = graph.state()["frame"]
    wait_for(lambda: len(graph.odom) > frames + 40 and len(graph.commands) > commands + 40,
             "the sim and teleop to go on after the pages closed")
    assert graph.state()["frame"] > frame  # the console still follows and answers
