"""Keyframe studio in a real browser: headless Chromium (Debian's package) driven by Playwright.

The test starts `watschel-studio` as its own process on a free port, opens the page, moves sliders,
reads the joint values and pulses shown, provokes an unreachable request, adds a keyframe (undo,
redo), edits its duration, saves and checks the saved YAML with load_gait(), publishes to a ROS 2
subscriber, runs the physics and the kinematic preview, opens a missing file, selects a keyframe. Screenshots are kept in
tests/artifacts/ (gitignored). Not skipped when Chromium is missing: it fails and says so.
"""
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory

from conftest import spin_for
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_ik.kinematics import UnreachableError, inverse
from watschel_keyframes.gait import load_gait

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"
CHROMIUM_ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"]  # software WebGL


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def studio(tmp_path):
    """(url, gait file, log) of a studio process editing a temp copy of the paper's gait."""
    gait = tmp_path / "paper.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", gait)
    log = tmp_path / "studio.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "watschel_studio.cli", "--gait", str(gait),
                                 "--port", str(free_port()), "--no-browser"], stdout=fh, stderr=subprocess.STDOUT,
                                cwd=ROOT)
        try:
            url = None
            end = time.monotonic() + 30
            while url is None and time.monotonic() < end and proc.poll() is None:
                m = re.search(r"at (http://\S+)", log.read_text())
                url = m.group(1) if m else None
                time.sleep(0.1)
            assert url, f"studio did not start:\n{log.read_text()}"
            yield url, gait, log
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                assert proc.wait(10) == 0, log.read_text()
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                raise


@pytest.fixture
def page():
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium")
    assert exe, "Debian's chromium is not installed (.ci/apt-packages.txt lists it): the browser test cannot run"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        pg.set_default_timeout(15_000)
        try:
            yield pg
        finally:
            ARTIFACTS.mkdir(exist_ok=True)
            pg.screenshot(path=str(ARTIFACTS / "studio_last.png"))  # the page as the test left it
            browser.close()


def wait_until(predicate, timeout=10.0, what="condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def joint_row(page, symbol: str) -> str:
    return page.locator("tr", has_text=symbol).first.inner_text()


def test_studio_in_chromium(studio, page, ros_node, geometry, servos):
    url, gait_file, log = studio
    ARTIFACTS.mkdir(exist_ok=True)
    page.goto(url)
    page.get_by_text("hip_z [m]").wait_for()
    sliders = page.get_by_role("slider")
    wait_until(lambda: sliders.count() == 8, what="8 sliders")
    hip_z, alpha, sd1 = sliders.nth(0), sliders.nth(1), sliders.nth(2)
    # the first keyframe (stand_up) is loaded: hip_z 83 mm
    assert float(hip_z.get_attribute("aria-valuenow")) == pytest.approx(0.083)

    # move the hip_z slider 20 ticks of 0.1 mm down and alpha 50 ticks of 1 mrad up, with the keyboard
    hip_z.focus()
    for _ in range(20):
        hip_z.press("ArrowLeft")
    # the client throttles updates; a user finishes one slider before grabbing the next
    wait_until(lambda: "81.00 mm" in page.locator("tr", has_text="hip_z").first.inner_text(), what="hip_z 81 mm")
    alpha.focus()
    for _ in range(50):
        alpha.press("ArrowRight")
    pose = np.array([0.081, 0.05, -0.005, -0.005])  # stand_up's feet, 5 mm ahead of the hip ends
    q = inverse(pose, geometry, method="grid", servos=servos)
    pulses = servos.to_pulse(q)
    wait_until(lambda: f"{q[0]:+.4f}" in joint_row(page, "δ11 right_hip"),
               what=f"δ11 = {q[0]:+.4f} shown after the slider moves")
    for j, sym in enumerate(("δ11 right_hip", "δ12 right_knee", "δ21 left_hip", "δ22 left_knee")):
        row = joint_row(page, sym)
        assert f"{q[j]:+.4f}" in row and str(pulses[j]) in row, (sym, row)
        # the joint sliders followed the IK
        assert float(sliders.nth(4 + j).get_attribute("aria-valuenow")) == pytest.approx(q[j], abs=1e-6)
    assert float(hip_z.get_attribute("aria-valuenow")) == pytest.approx(0.081)

    # an unreachable request: stepp_diff_1 to its maximum at this height is shown as such, nothing moves
    with pytest.raises(UnreachableError):
        inverse([0.081, 0.05, 0.0354, -0.005], geometry)
    sd1.focus()
    sd1.press("End")
    page.get_by_text("unreachable").first.wait_for()
    wait_until(lambda: float(sd1.get_attribute("aria-valuenow")) == pytest.approx(-0.005), what="slider reset")
    assert f"{q[0]:+.4f}" in joint_row(page, "δ11 right_hip")
    page.screenshot(path=str(ARTIFACTS / "studio_unreachable.png"))

    # add the current pose as a keyframe after the selected one, save, the file validates
    page.get_by_role("tab", name="Keyframes").click()
    page.get_by_role("button", name="Add", exact=True).click()
    added = page.locator("td", has_text="keyframe_1")
    added.first.wait_for()
    page.get_by_role("button", name="Undo", exact=True).click()
    wait_until(lambda: added.count() == 0, what="undo of the add")
    page.get_by_role("button", name="Redo", exact=True).click()
    added.first.wait_for()
    # the new keyframe's segment duration in the 'real' profile (the selected profile)
    seg = page.get_by_label("segment into it [s]")
    seg.fill("0.25")
    page.get_by_text("'keyframe_1': segment 0.250 s in profile 'real'").wait_for()
    page.get_by_role("button", name="Save", exact=True).click()
    page.get_by_text("saved ").first.wait_for()
    page.screenshot(path=str(ARTIFACTS / "studio_keyframes.png"))
    g = load_gait(gait_file)
    assert g.start[:2] == ("stand_up", "keyframe_1")
    np.testing.assert_allclose(g.keyframes["keyframe_1"], pose, atol=1e-9)
    assert g.profiles["real"]["keyframe_1"] == 0.25 and g.profiles["sim"]["keyframe_1"] == 0.3
    assert "# The paper's walking gait" in gait_file.read_text()  # comments kept
    for profile in g.profiles:
        seq = g.joint_sequence(profile, geometry=geometry)
        seq.validate(geometry)
        np.testing.assert_allclose(seq.positions[1], q)

    # physics preview in the MuJoCo twin: verdict and distance walked
    page.get_by_role("tab", name="Play").click()
    page.get_by_role("button", name="Physics", exact=True).click()
    result = page.get_by_text(re.compile(r"Walked [+-]\d+\.\d mm"))
    result.wait_for(timeout=30_000)
    assert re.search(r"stayed up|fell|blew up", page.inner_text("body"))
    page.get_by_text(re.compile("physics preview done")).wait_for(timeout=30_000)
    page.screenshot(path=str(ARTIFACTS / "studio_physics.png"))

    # publish: the sequence arrives on keyframe_sequence (the studio process shares this test's ROS domain)
    node, _, ex = ros_node
    got = []
    node.create_subscription(JointTrajectory, TOPIC, got.append, sequence_qos())
    page.get_by_role("button", name="Publish", exact=True).click()
    assert spin_for(ex, lambda: bool(got), 20.0), "nothing arrived on keyframe_sequence"
    sent = KeyframeSequence.from_msg(got[0])
    want = g.joint_sequence("real", geometry=geometry)
    np.testing.assert_allclose(sent.times, want.times, atol=1e-9)
    np.testing.assert_allclose(sent.positions, want.positions, atol=1e-12)
    page.get_by_text(re.compile(r"sent \d+ keyframes .* to 1 subscriber")).first.wait_for()

    # kinematic preview, stopped half-way
    page.get_by_role("button", name="Kinematic", exact=True).click()
    page.get_by_text(re.compile(r"kinematic preview: t = \d")).first.wait_for()
    page.get_by_role("button", name="Stop", exact=True).click()
    page.get_by_text(re.compile("kinematic preview stopped at")).wait_for()

    # a file that does not load: visible message, the open gait stays
    page.get_by_role("tab", name="Keyframes").click()
    path_box = page.locator(f'input[value="{gait_file}"]')  # the "path" box shows the open file
    path_box.fill(str(gait_file.with_name("missing.yaml")))
    page.get_by_role("button", name="Open", exact=True).click()
    page.get_by_text(re.compile("cannot open gait: .*missing.yaml")).first.wait_for()
    assert page.locator("td", has_text="keyframe_1").count() == 1

    # select a keyframe: its pose is loaded (lean right: alpha 0.3 rad, the body over the right foot)
    page.get_by_role("combobox", name="keyframe").click()
    page.get_by_role("option", name="02 start lean_right_first").click()
    page.get_by_text("selected 'lean_right_first'").wait_for()
    q = inverse(g.keyframes["lean_right_first"], geometry, method="grid", servos=servos)
    wait_until(lambda: f"{q[0]:+.4f}" in joint_row(page, "δ11 right_hip"), what="lean_right_first's δ11")

    page.get_by_role("tab", name="Pose").click()
    page.get_by_text("hip_z [m]").wait_for()
    close = page.locator(".mantine-Notification-closeButton")
    for k in reversed(range(close.count())):  # clear the notifications for the picture
        close.nth(k).click()
    time.sleep(1.0)  # let the last scene update render
    page.screenshot(path=str(ARTIFACTS / "studio.png"))
    assert "Traceback" not in log.read_text(), log.read_text()
