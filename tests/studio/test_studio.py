"""The studio in a real browser: set up, watch, replay, sweep, and what it refuses."""

import csv
import http.client
import json
import re
import subprocess

from conftest import SANS, small_scenario, small_sweep
from playwright.sync_api import expect


def number(page, testid):
    text = page.get_by_test_id(testid).text_content()
    return float(text)


def wait_paused(page):
    expect(page.get_by_test_id("pause")).to_be_disabled()
    page.wait_for_timeout(300)


def test_set_up_play_pause_step_reset_and_a_bad_value(studio, page):
    s = studio("scenarios/find_max_source.toml")
    page.goto(s.url)
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    expect(page.get_by_test_id("step-count")).to_have_text("0")
    expect(page.get_by_test_id("arena")).to_be_visible()
    assert page.get_by_test_id("plot").count() >= 3
    count = page.locator('[data-key="swarm.count"]')
    expect(count).to_have_value("5")
    count.fill("12")
    count.press("Enter")
    page.get_by_test_id("reset").click()
    expect(page.get_by_test_id("robot-count")).to_have_text("12")
    expect(page.get_by_test_id("step-count")).to_have_text("0")

    page.get_by_test_id("play").click()
    page.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) > 20")
    page.get_by_test_id("pause").click()
    # What the page showed when paused is where the run stands: frames on their way
    # are dropped and the run taken back to it.
    held = number(page, "step-count")
    page.wait_for_timeout(600)
    assert number(page, "step-count") == held, "paused, the run holds"
    expect(page.get_by_test_id("pause")).to_be_disabled()
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("step-count")).to_have_text(str(int(held) + 1))
    assert abs(number(page, "time") - (held + 1) * 0.01) < 0.006, "t_k = k dt"

    count.fill("-3")
    count.press("Enter")
    error = page.get_by_test_id("error")
    expect(error).to_be_visible()
    expect(error).to_contain_text("swarm.count")
    expect(error).to_contain_text("at least 1")
    # The bad value changed nothing: the run goes on with its 12 robots.
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("step-count")).to_have_text(str(int(held) + 2))
    expect(page.get_by_test_id("robot-count")).to_have_text("12")
    count.fill("6")
    count.press("Enter")
    expect(error).to_be_empty()
    expect(page.get_by_test_id("robot-count")).to_have_text("6")


def test_pausing_at_once_holds_and_a_step_takes_one_more(studio, page, tmp_path):
    s = studio(small_scenario(tmp_path, duration_s=600.0), cwd=tmp_path)
    page.goto(s.url)
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    for speed in ["1", "10", "100"]:
        page.select_option("#speed", speed)
        page.get_by_test_id("play").click()
        page.wait_for_timeout(400)
        page.get_by_test_id("pause").click()
        held = number(page, "step-count")
        page.wait_for_timeout(400)
        assert number(page, "step-count") == held, f"speed {speed}: paused at {held}"
        page.get_by_test_id("step").click()
        expect(page.get_by_test_id("step-count")).to_have_text(str(int(held) + 1))


def test_keys_the_file_leaves_out_are_controls_at_their_defaults(studio, page, tmp_path):
    s = studio(small_scenario(tmp_path), cwd=tmp_path)
    page.goto(s.url)
    seed = page.locator('[data-key="seed"]')
    expect(seed).to_have_value("0")
    gain = page.locator('[data-key="behavior[1].gain"]')
    expect(gain).to_have_value("1.0")
    expect(page.locator('[data-key="swarm.count"]')).to_have_attribute("min", "1")
    gain.fill("2.5")
    gain.press("Enter")
    expect(page.get_by_test_id("error")).to_be_empty()
    expect(page.locator("#toml")).to_have_value(re.compile(r"gain = 2\.5"))


def test_a_run_plays_to_its_end_and_shows_its_metrics(studio, page, tmp_path):
    scenario = small_scenario(tmp_path, duration_s=0.5)
    s = studio(scenario, cwd=tmp_path)
    page.goto(s.url)
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    page.select_option("#speed", "0")
    page.get_by_test_id("play").click()
    expect(page.get_by_test_id("step-count")).to_have_text("50")
    expect(page.locator("#metrics")).to_contain_text("rise_time_s")
    expect(page.get_by_test_id("play")).to_be_enabled()


def test_draw_every_n_steps_draws_only_those(studio, page, tmp_path):
    s = studio(small_scenario(tmp_path), cwd=tmp_path)
    page.goto(s.url)
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    page.fill("#draw-every", "7")
    page.press("#draw-every", "Enter")
    for _ in range(3):
        page.get_by_test_id("step").click()
        page.wait_for_timeout(100)
    page.get_by_test_id("play").click()
    page.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) > 30")
    page.get_by_test_id("pause").click()
    wait_paused(page)
    assert number(page, "step-count") % 7 == 0


def test_a_saved_scenario_keeps_its_comments_and_stays_inside_the_project(studio, page, tmp_path):
    s = studio(small_scenario(tmp_path), cwd=tmp_path)
    page.goto(s.url)
    count = page.locator('[data-key="swarm.count"]')
    expect(count).to_have_value("5")
    count.fill("7")
    count.press("Enter")
    expect(page.get_by_test_id("robot-count")).to_have_text("7")
    page.fill("#save-as", "saved.toml")
    page.click("#save-as-button")
    expect(page.locator("#saved")).to_contain_text("saved.toml")
    text = (tmp_path / "saved.toml").read_text()
    assert "count = 7   # N" in text and "# A short find-max run" in text, text
    page.fill("#save-as", "../escaped.toml")
    page.click("#save-as-button")
    expect(page.get_by_test_id("error")).to_contain_text("outside the project")
    assert not (tmp_path.parent / "escaped.toml").exists()


def test_a_run_folder_replays_with_its_time_slider_from_csv_or_mcap(studio, page, tmp_path):
    scenario = small_scenario(tmp_path, duration_s=1.0)
    subprocess.run([SANS, "run", str(scenario), "--out", str(tmp_path / "run")], check=True, capture_output=True)
    with open(tmp_path / "run" / "samples.csv") as f:
        rows = list(csv.DictReader(f))
    times = [float(r["t_s"]) for r in rows if r["robot"] == "0"]
    s = studio("run", cwd=tmp_path)
    page.goto(s.url)
    scrubber = page.get_by_test_id("scrubber")
    expect(scrubber).to_be_visible()
    expect(scrubber).to_have_attribute("max", str(len(times) - 1))
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    scrubber.fill("60")
    expect(page.get_by_test_id("step-count")).to_have_text("60")
    assert abs(number(page, "time") - times[60]) < 0.006
    scrubber.fill("10")
    expect(page.get_by_test_id("step-count")).to_have_text("10")
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("step-count")).to_have_text("11")
    page.get_by_test_id("play").click()
    page.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) > 20")

    (tmp_path / "run" / "samples.csv").unlink()
    page.reload()
    expect(scrubber).to_have_attribute("max", str(len(times) - 1))
    scrubber.fill("60")
    expect(page.get_by_test_id("step-count")).to_have_text("60")
    assert abs(number(page, "time") - times[60]) < 0.006, "run.mcap's times"


def test_a_small_sweep_finishes_and_a_point_opens_its_recorded_run(studio, page, tmp_path):
    small_sweep(tmp_path)
    s = studio("sweep.toml", cwd=tmp_path)
    page.goto(s.url)
    progress = page.get_by_test_id("sweep-progress")
    expect(progress).to_have_attribute("data-state", "finished", timeout=60_000)
    expect(progress).to_contain_text("4/4 runs")
    expect(page.get_by_test_id("error")).to_be_empty()
    charts = page.locator("#sweep-plots [data-testid=plot]")
    assert charts.count() >= 3
    expect(charts.first).to_contain_text("swarm.count")
    out = [p for p in (tmp_path / "out").iterdir() if p.name.startswith("studio-sweep")]
    assert len(out) == 1 and (out[0] / "summary.csv").is_file()
    over = charts.first.locator(".u-over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    page.mouse.move(box["x"] + 2, box["y"] + box["height"] / 2)
    page.mouse.click(box["x"] + 2, box["y"] + box["height"] / 2)
    expect(page.get_by_test_id("scrubber")).to_be_visible()
    expect(page.get_by_test_id("robot-count")).to_have_text("3")
    # A reload watches the same sweep: it does not run it again.
    page.reload()
    expect(progress).to_have_attribute("data-state", "finished")
    expect(progress).to_contain_text("4/4 runs")
    assert len([p for p in (tmp_path / "out").iterdir() if p.name.startswith("studio-sweep")]) == 1


def request(port, path, headers):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    c.putrequest("GET", path, skip_host=True)
    for k, v in headers.items():
        c.putheader(k, v)
    c.endheaders()
    r = c.getresponse()
    return r.status, r.read()


def test_it_serves_only_its_assets_to_its_own_origin(studio):
    s = studio("scenarios/find_max_source.toml")
    host = {"Host": f"127.0.0.1:{s.port}"}
    assert request(s.port, "/", host)[0] == 200
    assert request(s.port, "/vendor/three.LICENSE", host)[0] == 200
    for path in ["/../Cargo.toml", "/scenarios/find_max_source.toml", "/%2e%2e/Cargo.toml", "/etc/passwd"]:
        assert request(s.port, path, host)[0] == 404, path
    assert request(s.port, "/", {"Host": f"evil.example:{s.port}"})[0] == 403, "another host name"
    assert request(s.port, "/", {**host, "Origin": "http://evil.example"})[0] == 403
    upgrade = {**host, "Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version": "13"}
    assert request(s.port, "/ws", {**upgrade, "Origin": "http://evil.example"})[0] == 403
    assert request(s.port, "/ws", upgrade)[0] == 403, "a socket without an origin"
    assert request(s.port, "/ws", {**upgrade, "Origin": f"http://127.0.0.1:{s.port}"})[0] == 101


SOCKET = """async (messages) => {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  const got = [];
  await new Promise((ok) => { ws.onopen = ok; });
  ws.onmessage = (e) => { if (typeof e.data === "string") got.push(JSON.parse(e.data)); };
  for (const m of messages) {
    if (m === "BINARY") ws.send(new Uint8Array([1, 2, 3]));
    else ws.send(typeof m === "string" ? m : JSON.stringify(m));
    await new Promise((ok) => setTimeout(ok, 150));
  }
  ws.close();
  return got;
}"""


def test_bad_messages_and_paths_get_errors_and_the_session_goes_on(studio, page):
    s = studio("scenarios/find_max_source.toml")
    page.goto(s.url)
    expect(page.get_by_test_id("robot-count")).to_have_text("5")
    got = page.evaluate(
        SOCKET,
        [
            "not json",
            {"op": "nope"},
            {"op": "set"},
            "BINARY",
            {"op": "open", "path": "/etc/passwd"},
            {"op": "replay", "path": "../../"},
            {"op": "seek", "index": -1},
            {"op": "draw_every", "value": 0},
            {"op": "list"},
        ],
    )
    errors = [m["message"] for m in got if m["type"] == "error"]
    assert len(errors) == 8, errors
    assert "not JSON" in errors[0] and "unknown op `nope`" in errors[1] and "`key`" in errors[2]
    assert "outside the project" in errors[4], errors[4]
    files = [m for m in got if m["type"] == "files"]
    assert files and any(f["path"] == "scenarios/find_max_source.toml" for f in files[0]["files"])
    assert not any("passwd" in json.dumps(m) for m in got if m["type"] != "error")
    # The page's own session never noticed.
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("step-count")).to_have_text("1")


def test_two_tabs_a_closed_tab_and_a_reload(studio, browser):
    s = studio("scenarios/find_max_source.toml")
    context = browser.new_context()
    a, b = context.new_page(), context.new_page()
    for p in (a, b):
        p.goto(s.url)
        expect(p.get_by_test_id("robot-count")).to_have_text("5")
    a.get_by_test_id("step").click()
    a.get_by_test_id("step").click()
    expect(a.get_by_test_id("step-count")).to_have_text("2")
    expect(b.get_by_test_id("step-count")).to_have_text("0")
    b.get_by_test_id("play").click()
    a.close()
    b.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) > 10")
    b.reload()
    expect(b.get_by_test_id("step-count")).to_have_text("0")
    b.get_by_test_id("step").click()
    expect(b.get_by_test_id("step-count")).to_have_text("1")
    context.close()


def test_a_missions_phase_and_marks_are_shown(studio, page):
    s = studio("scenarios/map_maxima.toml")
    page.goto(s.url)
    expect(page.locator("#phase")).to_contain_text("phase climb")
    page.select_option("#speed", "0")
    page.get_by_test_id("play").click()
    page.wait_for_function("window.sansStudio.marks >= 2", timeout=30_000)
    expect(page.locator("#metrics")).to_contain_text("path_length_m", timeout=30_000)
    assert number(page, "step-count") == 30000


def test_a_replay_played_to_its_end_can_play_again_and_a_step_while_playing_is_one_more(studio, page, tmp_path):
    scenario = small_scenario(tmp_path, duration_s=1.0)
    subprocess.run([SANS, "run", str(scenario), "--out", str(tmp_path / "run")], check=True, capture_output=True)
    s = studio("run", cwd=tmp_path)
    page.goto(s.url)
    expect(page.get_by_test_id("scrubber")).to_be_visible()
    page.select_option("#speed", "10")
    page.get_by_test_id("play").click()
    expect(page.get_by_test_id("step-count")).to_have_text("100")
    expect(page.get_by_test_id("play")).to_be_enabled()
    page.get_by_test_id("scrubber").fill("5")
    expect(page.get_by_test_id("step-count")).to_have_text("5")
    page.select_option("#speed", "1")
    page.get_by_test_id("play").click()
    page.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) > 20")
    # A step while playing pauses where the page is, then takes one sample more.
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("pause")).to_be_disabled()
    page.wait_for_timeout(300)  # the state, then the step's own frame
    held = number(page, "step-count")
    page.wait_for_timeout(300)
    assert number(page, "step-count") == held
    page.get_by_test_id("step").click()
    expect(page.get_by_test_id("step-count")).to_have_text(str(int(held) + 1))


def test_a_link_in_a_run_folder_to_a_file_elsewhere_is_refused(studio, page, tmp_path):
    project, elsewhere = tmp_path / "project", tmp_path / "elsewhere"
    project.mkdir()
    elsewhere.mkdir()
    scenario = small_scenario(elsewhere, duration_s=0.2)
    subprocess.run([SANS, "run", str(scenario), "--out", str(elsewhere / "run")], check=True, capture_output=True)
    (project / "run").mkdir()
    for name in ["scenario.toml", "samples.csv"]:
        (project / "run" / name).symlink_to(elsewhere / "run" / name)
    s = studio(cwd=project)
    page.goto(s.url)
    got = page.evaluate(SOCKET, [{"op": "replay", "path": "run"}])
    errors = [m["message"] for m in got if m["type"] == "error"]
    assert errors and "outside the project" in errors[0], got
    assert not any(m["type"] == "replay" for m in got)
