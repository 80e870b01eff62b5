"""The warm service (``bakgrasp serve``) as a lab runs it: a real uvicorn process on 127.0.0.1, real HTTP, the
CLI on the same session files, and the operator page in a real headless browser (Debian's chromium)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import requests

from bakgrasp.planner.service import spawn

from .conftest import cli


@pytest.fixture(scope="module")
def service(tiny_model, mallet_obj, depth_scene, tmp_path_factory):
    """(base URL, root folder) of a service started on 127.0.0.1 with the tiny model; the mallet and the
    depth scene copied under its root."""
    root = tmp_path_factory.mktemp("service")
    shutil.copy(mallet_obj, root / "mallet.obj")
    for k in ("depth", "intrinsics", "pose"):
        shutil.copy(depth_scene[k], root / Path(depth_scene[k]).name)
    proc, url = spawn(tiny_model, root)
    try:
        yield url, root
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def post(url, path, **body):
    return requests.post(url + path, json=body, timeout=120)


def test_score_plan_and_a_session_over_http(service, tiny_model):
    url, root = service
    health = requests.get(url + "/health", timeout=5).json()
    assert health["model"] == str(Path(tiny_model).resolve()) and health["root"] == str(root.resolve())
    r = post(url, "/score", mesh="mallet.obj", task="pound", top=3)
    assert r.ok and [g["rank"] for g in r.json()["grasps"]] == [1, 2, 3]
    ros = post(url, "/score", mesh="mallet.obj", task="pound", top=1, format="ros", frame_id="bench").json()
    assert ros["grasps"][0]["grasp"]["header"]["frame_id"] == "bench"
    plan = post(
        url, "/plan", depth="depth.png", intrinsics="intrinsics.json", camera_pose="pose.json", task="pound", top=2
    )
    assert plan.ok and len(plan.json()["grasps"]) == 2
    new = post(url, "/session/new", file="s.json", mesh="mallet.obj", task="pound", method="se", trials=4)
    assert new.ok and new.json()["trials"] == 4
    first = post(url, "/session/ask", file="s.json").json()
    assert post(url, "/session/ask", file="s.json").json() == first  # the same until told
    assert post(url, "/session/tell", file="s.json", score=3).json()["trials_told"] == 1
    # the CLI acts on the same file: the service's session and the CLI's are one
    cli("session", "ask", root / "s.json", "--json")
    cli("session", "tell", root / "s.json", "1")
    shown = requests.get(url + "/session/show", params={"file": "s.json"}, timeout=30).json()
    assert [h["score"] for h in shown["history"]] == [3, 1]
    post(url, "/session/ask", file="s.json")
    assert post(url, "/session/reject", file="s.json", reason="no IK").json()["rejected"] == 1
    scene = requests.get(url + "/session/scene", params={"file": "s.json"}, timeout=30).json()
    assert len(scene["faces"]) > 0 and np.asarray(scene["vertices"]).shape[1] == 3 and len(scene["trials"]) == 2


def test_bad_requests_get_one_line_and_the_right_status(service):
    url, _ = service
    out = post(url, "/score", mesh="../outside.obj", task="pound")
    assert out.status_code == 400 and "only under its root" in out.json()["detail"]
    missing = post(url, "/session/ask", file="nowhere.json")
    assert missing.status_code == 404 and "nowhere.json" in missing.json()["detail"]
    assert post(url, "/score", mesh="mallet.obj", task="juggle").status_code == 400
    assert post(url, "/session/tell", file="x.json").status_code == 422  # no score: FastAPI's validation
    post(url, "/session/new", file="t.json", mesh="mallet.obj", task="pound", trials=3)
    told = post(url, "/session/tell", file="t.json", score=2)
    assert told.status_code == 400 and "tell without ask" in told.json()["detail"]
    assert post(url, "/session/new", file="t.json", mesh="mallet.obj", task="pound").status_code == 400  # exists
    assert requests.get(url + "/docs", timeout=5).ok  # FastAPI's OpenAPI page


def test_the_operator_page_scores_a_grasp_in_a_real_browser(service, tmp_path):
    """Chromium headless (Selenium): the page loads the session, draws the object and the proposed gripper,
    and its button 3 tells the score into the session file; the screenshot is kept in the test's folder."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    url, root = service
    post(url, "/session/new", file="page.json", mesh="mallet.obj", task="pound", method="se", trials=4)
    post(url, "/session/ask", file="page.json")
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1100,800"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    try:
        driver.get(url + "/?file=page.json")
        wait = WebDriverWait(driver, 60)
        wait.until(lambda d: "trial 1" in d.find_element(By.ID, "proposal").text)
        drawn = driver.execute_script(
            "const c = document.getElementById('view').getContext('2d').getImageData(0, 0, 640, 480).data;"
            "let red = 0, grey = 0; for (let i = 0; i < c.length; i += 4) {"
            "  if (c[i] > 180 && c[i + 1] < 80 && c[i + 2] < 80) red++;"
            "  else if (c[i + 3] > 0 && Math.abs(c[i] - c[i + 1]) < 20 && c[i] < 240) grey++; }"
            "return [red, grey];"
        )
        assert drawn[0] > 50 and drawn[1] > 2000  # the proposed gripper (red) and the shaded object
        driver.find_element(By.CSS_SELECTOR, ".score[data-score='3']").click()
        wait.until(lambda d: "scored 3" in d.find_element(By.ID, "status").text)
        shot = tmp_path / "operator.png"
        driver.save_screenshot(str(shot))
        print(f"operator page screenshot: {shot}")
        assert shot.stat().st_size > 10_000
    finally:
        driver.quit()
    doc = json.loads((root / "page.json").read_text())
    assert [t["score"] for t in doc["trials"]] == [3.0] and doc["pending"][0]["trial"] == 1  # the next is asked
