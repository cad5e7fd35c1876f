"""The teacher's console in a real headless browser (Debian's chromium driven by Selenium), against sim_node in
realtime, teleop_node and web_console_node in this process: a fresh page asks for an arrow key to start and the
teacher boat waits for it, the page draws the course, the boats move in it, the phase, the teaching's progress, the
release and the summed reward show, a held ArrowLeft turns the teacher boat counter-clockwise in the sim for longer
than one key press would (the page repeats a held key), a robot taken over with its key turns under the held arrow
(teleop_node's takeover records) and is given back with a click on the teacher's name, several pages follow at
once, and closing the pages stops no node."""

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
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import stamp_ns
from sail_common.messages import yaw_of_quaternion
from sail_common.qos import COMMAND, LATCHED, SENSOR
from sail_common.records import TAKEOVER
from sail_sim.nodes.sim_node import SimNode
from sail_teleop.core.keys import HOLD_TIMEOUT_S
from sail_teleop.core.steering import START_TEXT
from sail_teleop.nodes.teleop_node import TeleopNode
from sail_teleop.nodes.web_console_node import WebConsoleNode

os.environ["SE_AVOID_STATS"] = "true"  # Selenium's manager sends no statistics; the driver's path is given below
from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from sensor_msgs.msg import PointCloud2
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
    takeovers: list = field(default_factory=list)  # (frame stamp ns, in_control, yaw rate) of robot1's records

    def state(self) -> dict:
        connection = http.client.HTTPConnection("127.0.0.1", self.console.server.port, timeout=10.0)
        connection.request("GET", "/state")
        body = connection.getresponse().read()
        connection.close()
        return json.loads(body)


def on_takeover(graph: Graph, msg: PointCloud2) -> None:
    assert TAKEOVER.fault(msg) is None
    in_control, yaw_rate = (float(v) for v in TAKEOVER.values(msg))
    graph.takeovers.append((stamp_ns(msg.header.stamp), in_control, yaw_rate))


def on_odom(graph: Graph, msg: Odometry) -> None:
    p = msg.pose.pose.position
    graph.odom.append((stamp_ns(msg.header.stamp), p.x, p.y, yaw_of_quaternion(msg.pose.pose.orientation),
                       msg.twist.twist.angular.z))


@pytest.fixture
def graph(ros_context) -> Iterator[Graph]:
    executor = SingleThreadedExecutor(context=ros_context)
    sim = SimNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("boats", value=["teacher", "robot1"]),
        Parameter("contact_resets_to_start", value=True),  # a boat at the shore restarts: the boats keep moving
        Parameter("hold_until_command", value=["teacher"])])  # frame 0 until the teacher's first command
    teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("cmd_vel_topic", value="teacher/cmd_vel"), Parameter("takeover_boats", value=["robot1"])])
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=[Parameter("port", value=0)])
    probe = Node("web_console_browser_probe", context=ros_context, namespace=NS)
    g = Graph(sim, teleop, console, probe)
    probe.create_subscription(Odometry, "teacher/odom", lambda m: on_odom(g, m), SENSOR)
    probe.create_subscription(TwistStamped, "teacher/cmd_vel", g.commands.append, COMMAND)
    probe.create_subscription(PointCloud2, "robot1/takeover", lambda m: on_takeover(g, m), COMMAND)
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


def check_waits_for_the_first_key(driver, graph: Graph) -> None:
    """A fresh page asks for an arrow key and the teacher boat waits for it: teleop_node publishes nothing and the sim
    holds the world at frame 0 until the teacher's first command; after the key it goes."""
    wait_status(driver, lambda s: s["connected"] and s["course_drawn"] and not s["started"]
                and s["steering"].startswith(START_TEXT), "the call to start")
    assert driver.find_element(By.ID, "steering").text.startswith(START_TEXT)
    wait_for(lambda: graph.teleop.newest_frame is not None, "teleop to hear frame 0")
    assert graph.sim.world.frame == 0 and {r[0] for r in graph.odom} <= {0}
    assert graph.commands == [] and not graph.teleop.steering.started
    ActionChains(driver).send_keys(Keys.ARROW_DOWN).perform()  # a stop key: the first key, the boat goes straight
    wait_for(lambda: graph.commands, "teleop's first command")
    wait_status(driver, lambda s: s["started"] and s["steering"] == "the keys steer teacher", "the start shown")
    wait_for(lambda: any(r[0] > 0 and r[1:3] != graph.odom[0][1:3] for r in graph.odom), "the teacher to sail")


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


def progress_message(phase: str, step: int, rounds: int, left: int, anchor: int, released: bool) -> String:
    return String(data=json.dumps({"phase": phase, "step": step, "teacher_rounds": rounds, "teacher_rounds_left": left,
                                   "anchor_steps_left": anchor, "released": released}))


def check_progress_and_release(driver, graph: Graph) -> None:
    progress = graph.probe.create_publisher(String, "sail_agent/progress", LATCHED)
    wait_for(lambda: progress.get_subscription_count() >= 1, "the console's progress subscription")
    progress.publish(progress_message("teach", 4800, 3, 7, 0, False))
    status = wait_status(driver, lambda s: (s["teacher_rounds"], s["teacher_rounds_left"]) == (3, 7),
                         "the teaching rounds")
    rounds = "teaching rounds: 3 done, 7 left before the robots are released"
    assert not status["released"] and status["progress"][0] == rounds
    assert driver.find_element(By.ID, "progress-lines").text.splitlines()[0] == rounds
    progress.publish(progress_message("anchor", 12_000, 10, 0, 4000, True))
    status = wait_status(driver, lambda s: s["released"], "the release")
    assert status["progress"][0] == "teaching rounds: 10 done"
    assert status["progress"][1].startswith("robots released at step 12,000: they sail on their own; your boat is "
                                            "anchored for about ")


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


def check_takeover_of_a_robot(driver, graph: Graph) -> None:
    """Key 1 takes over robot1: the held ArrowLeft goes into its takeover records (in control, the world's turn
    rate), the teacher boat goes straight; a click on the teacher's name gives the keys back."""
    left = float(np.float32(graph.teleop.keys.turn_rate_radps))  # a record's values are float32
    ActionChains(driver).send_keys("1").perform()
    wait_status(driver, lambda s: s["steered"] == "robot1", "robot1 steered")
    assert driver.find_element(By.ID, "steering").text.startswith("the keys steer robot1 (taken over")
    commands = len(graph.commands)
    since_ns = wait_for(lambda: graph.takeovers, "robot1's takeover records")[-1][0]
    ActionChains(driver).key_down(Keys.ARROW_LEFT).perform()
    try:
        wait_for(lambda: sum(r[0] > since_ns and r[1:] == (1.0, left) for r in graph.takeovers) >= 40,
                 "a second of robot1 taken over, turning left")
    finally:
        ActionChains(driver).key_up(Keys.ARROW_LEFT).perform()
    assert {r[1:] for r in graph.takeovers if r[0] > since_ns} <= {(1.0, left), (1.0, 0.0)}
    assert {m.twist.angular.z for m in graph.commands[commands:]} == {0.0}  # the teacher boat straight meanwhile
    teacher = driver.find_element(By.XPATH, "//tbody[@id='boats']/tr[td[1][normalize-space()='teacher']]/td[1]")
    teacher.click()
    wait_status(driver, lambda s: s["steered"] == "teacher" and s["steering"] == "the keys steer teacher",
                "the keys back on the teacher boat")
    back_ns = graph.takeovers[-1][0]
    wait_for(lambda: any(r[0] > back_ns for r in graph.takeovers), "a record after the release")
    assert {r[1:] for r in graph.takeovers if r[0] > back_ns} == {(0.0, 0.0)}  # left to the agent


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
    check_waits_for_the_first_key(browser, graph)
    check_course_and_boats(browser, graph)
    check_progress_and_release(browser, graph)
    check_held_left_turns_the_teacher(browser, graph)
    check_takeover_of_a_robot(browser, graph)
    check_several_pages(browser, graph)
    browser.quit()  # every page closes
    wait_for(lambda: not stream_threads(), "the pages' streams to end")
    frames, commands = len(graph.odom), len(graph.commands)
    frame = graph.state()["frame"]
    wait_for(lambda: len(graph.odom) > frames + 40 and len(graph.commands) > commands + 40,
             "the sim and teleop to go on after the pages closed")
    assert graph.state()["frame"] > frame  # the console still follows and answers
