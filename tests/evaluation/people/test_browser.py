"""A person in a real (headless) Chromium: plays a responder by key presses and a click, and
flies the drone; the stored rows are checked. Set AIRSAR_SCREENSHOTS to a folder to keep the
page's screenshots (the README's picture comes from here)."""

from __future__ import annotations

import itertools
import json
import os
import shutil
from pathlib import Path

import pytest

from airsar_marl import make_scenario
from evaluation.results.store import ResultsStore
from play_server import chromium, play_server

pytestmark = pytest.mark.slow

#: Chromium as the machine's closed network needs it (no background connections, no sandbox
#: for root), headless.
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--window-size=1280,1000")
KEYS = ("ARROW_LEFT", "ARROW_UP", "ARROW_RIGHT", "ARROW_DOWN")


@pytest.fixture
def browser(tmp_path):
    path, driver_path = chromium()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = path
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path / 'chromium-profile'}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    driver.set_page_load_timeout(30)
    try:
        yield driver
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"
                  and "favicon.ico" not in e["message"]]
        assert not errors, errors  # the page ran without a script error
    finally:
        driver.quit()


def _text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


def _wait(driver, condition, timeout: float = 30.0):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(lambda d: condition())


def _over(driver) -> bool:
    return driver.find_element("id", "over-panel").is_displayed()


def _press(driver, key_names) -> None:
    """Press keys until the step advances (a refused move shows its reason and the next key
    is tried); returns once the step moved on or the episode is over."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    step = _text(driver, "step")
    for name in key_names:
        ActionChains(driver).send_keys(getattr(Keys, name)).perform()
        try:
            _wait(driver, lambda: _over(driver) or _text(driver, "step") != step
                  or _text(driver, "message") != "", timeout=10)
        except Exception:
            continue
        if _over(driver) or _text(driver, "step") != step:
            return
    raise AssertionError(f"no key moved on from step {step}: {_text(driver, 'message')}")


def _shoot(driver, tmp_path: Path, name: str) -> Path:
    shot = tmp_path / name
    driver.execute_script("window.scrollTo(0, 0)")
    driver.save_screenshot(str(shot))
    keep = os.environ.get("AIRSAR_SCREENSHOTS")
    if keep:
        shutil.copy(shot, Path(keep) / name)
    return shot


def _start(driver, url: str, participant: str | None = None) -> None:
    driver.get(url)
    _wait(driver, lambda: "Scenario" in _text(driver, "role-line"))
    if participant is not None:
        driver.find_element("id", "participant").send_keys(participant)
    driver.find_element("id", "start").click()
    _wait(driver, lambda: _text(driver, "step") == "0")


def test_a_person_plays_a_responder_by_key_presses(tmp_path, browser):
    store = tmp_path / "study.sqlite"
    with play_server(store, "--scenario", "building", "--condition", "keys",
                     "--sensor-range", "2") as url:
        _start(browser, url, participant="P-browser")
        assert _text(browser, "max-steps") == str(make_scenario("building").max_steps)
        legend = _text(browser, "legend")
        assert "the target you believe in" in legend and "drone's belief" in legend
        # the first move is a click on a neighbouring cell
        canvas = browser.find_element("id", "map")
        state = browser.execute_script("return window.airsarPage.state")
        cell = browser.execute_script("return window.airsarPage.cell")
        clicked = next(a for a in state["moves"] if a != "stay")
        row, col = browser.execute_script("return window.airsarPage.map.cells")[
            state["moves"][clicked]]
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(browser).move_to_element_with_offset(
            canvas, int((col + 0.5) * cell - canvas.size["width"] / 2),
            int((row + 0.5) * cell - canvas.size["height"] / 2)).click().perform()
        _wait(browser, lambda: _text(browser, "step") == "1")
        presses, shot = 1, None
        while not _over(browser):
            if presses == 8:  # a few steps in, the drone's belief has moved
                shot = _shoot(browser, tmp_path, "play-responder.png")
            _press(browser, KEYS[presses % 4:] + KEYS[:presses % 4])
            presses += 1
        shot = shot or _shoot(browser, tmp_path, "play-responder.png")
        assert shot.stat().st_size > 10_000
        outcome = _text(browser, "outcome")
        assert "found the survivor" in outcome or "Out of steps" in outcome
    with ResultsStore(store) as db:
        frame = db.frame("play")
    assert len(frame) == 1
    row = frame.iloc[0]
    human = json.loads(row["human"])
    trajectory = json.loads(row["trajectory"])
    assert (row["participant"], row["condition"], row["role"]) == ("P-browser", "keys",
                                                                   "responder")
    assert row["status"] == "ok" and bool(row["success"]) == ("found" in outcome)
    assert human["agent"] == "responder_0" and human["actions"][0] == clicked
    assert len(human["actions"]) == len(human["reaction_ms"]) == row["steps"]
    assert len(trajectory) == row["steps"] + 1
    assert all(ms >= 0 for ms in human["reaction_ms"])
    moved = [a[1] != b[1] for a, b in itertools.pairwise(trajectory)]  # responder_0's node
    assert moved == [action != "stay" for action in human["actions"]]


def test_a_person_flies_the_drone(tmp_path, browser):
    store = tmp_path / "study.sqlite"
    with play_server(store, "--role", "drone", "--participant", "P-pilot",
                     "--responder", "lazy") as url:
        _start(browser, url)
        assert "only what the drone sees" in _text(browser, "role-line")
        assert "drone_0 (you)" in _text(browser, "legend")
        state = browser.execute_script("return window.airsarPage.state")
        assert state["belief"] is None and state["you"] == "drone_0"
        presses = 0
        while not _over(browser):
            _press(browser, KEYS[presses % 4:] + KEYS[:presses % 4])
            presses += 1
        _shoot(browser, tmp_path, "play-drone.png")
    with ResultsStore(store) as db:
        frame = db.frame("play")
    row = frame.iloc[0]
    assert (row["participant"], row["role"], row["policy"]) == ("P-pilot", "drone", "human")
    assert row["responder"] == "lazy"
    human = json.loads(row["human"])
    assert human["agent"] == "drone_0" and len(human["actions"]) == row["steps"]


@pytest.mark.parametrize("role", ["responder", "drone"])
def test_a_person_plays_beside_a_two_drone_fleet(tmp_path, browser, role):
    """Playing a responder beside two coordinated drones, or flying drone_0 beside one."""
    store = tmp_path / "study.sqlite"
    with play_server(store, "--scenario", "building", "--drones", "2", "--role", role,
                     "--participant", "P-fleet") as url:
        _start(browser, url)
        line, legend = _text(browser, "role-line"), _text(browser, "legend")
        state = browser.execute_script("return window.airsarPage.state")
        assert {"drone_0", "drone_1"} <= set(state["agents"])
        assert "each drone's next move" in legend
        if role == "responder":
            assert "2 drones search with you" in line and "drones 0-1" in legend
            assert set(state["drones_next"]) == {"drone_0", "drone_1"}
        else:
            assert "You fly drone 0" in line and "1 more drone searches" in line
            assert "drone 0 (you) and drone 1" in legend
            assert set(state["drones_next"]) == {"drone_1"} and state["you"] == "drone_0"
        presses = 0
        while not _over(browser) and presses < 12:
            _press(browser, KEYS[presses % 4:] + KEYS[:presses % 4])
            presses += 1
        assert _shoot(browser, tmp_path, "play-fleet.png").stat().st_size > 10_000
    with ResultsStore(store) as db:
        frame = db.frame("play", statuses=("ok", "abandoned"))
    row = frame.iloc[0]
    assert (row["participant"], row["drones"], row["share"]) == ("P-fleet", 2, "all")
    assert json.loads(row["human"])["agent"] == ("responder_0" if role == "responder"
                                                 else "drone_0")
