"""The browser interface in a real headless Chromium (Selenium + chromedriver) against the real
microvold (tests/browser/web_ui_test.cpp starts it, with a replay session of the sample series).

Each step acts through the page as a person would (clicks, keys, a mouse drag) and checks the
result twice: on the page, and through the HTTP/JSON API with a bearer token, which reads what
the daemon stored. Screenshots of each screen go to SCREENSHOTS. Prints "ok" when all pass;
with --fps it also prints the 3D view's frames per second during a scripted drag.

usage: web_ui_check.py URL OPERATOR_TOKEN VIEWER_TOKEN SESSION_ID SCREENSHOTS
"""

import base64
import json
import struct
import sys
import time
import urllib.error
import urllib.request

from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import Select, WebDriverWait

from chromium import close, headless_chromium

URL, OPERATOR, VIEWER, SESSION, SHOTS = sys.argv[1:6]
WAIT = 60  # seconds any one condition may take (renders on a busy 2-core machine)


def api(method, request, token=OPERATOR):
    """The daemon's own answer, through the gateway with a bearer token (not the page)."""
    call = urllib.request.Request(
        f"{URL}api/v1/{method}", data=json.dumps(request).encode(),
        headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"})
    with urllib.request.urlopen(call) as reply:
        return json.load(reply)


def png_size(b64):
    """(width, height) of a base64 PNG, from its header."""
    raw = base64.b64decode(b64)
    assert raw[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", raw[16:24])


def check(condition, message):
    if not condition:
        raise AssertionError(message)


browser = headless_chromium()
wait = WebDriverWait(browser, WAIT)
by_id = lambda name: browser.find_element(By.ID, name)


def shot(name):
    browser.save_screenshot(f"{SHOTS}/{name}.png")


def login(token):
    browser.get(URL)
    wait.until(lambda b: by_id("token").is_displayed())
    by_id("token").send_keys(token)
    by_id("token").send_keys(Keys.ENTER)
    wait.until(lambda b: by_id("tabs").is_displayed())


def tab(name):
    browser.find_element(By.CSS_SELECTOR, f'#tabs button[data-tab="{name}"]').click()


def image_src(name):
    return by_id(name).get_attribute("src") or ""


try:
    # A wrong token is refused on the page, with the daemon's reason.
    browser.get(URL)
    wait.until(lambda b: by_id("token").is_displayed())
    by_id("token").send_keys("not-a-token" + Keys.ENTER)
    wait.until(lambda b: by_id("error").is_displayed())
    check("unknown token" in by_id("error").text, f"login error: {by_id('error').text!r}")

    login(OPERATOR)
    check("(operator)" in by_id("who").text, by_id("who").text)
    wait.until(lambda b: len(b.find_elements(By.CSS_SELECTOR, "#session-table tbody tr")) >= 1)
    shot("sessions")

    # Camera settings: applied through the form, stored with the session.
    tab("capture")
    browser.find_element(By.CSS_SELECTOR, "#camera-settings summary").click()
    form = by_id("camera-form")
    Select(form.find_element(By.NAME, "format")).select_by_visible_text("Mono8")
    form.find_element(By.NAME, "gain_db").send_keys("2.5")
    by_id("camera-apply").click()
    wait.until(lambda b: "camera settings stored" in b.find_element(By.ID, "camera-note").text)
    settings = api("GetSession", {"id": SESSION})["camera_settings"]
    check(settings["format"] == "Mono8" and settings["gain_db"] == 2.5, f"settings {settings}")

    # Live preview: frames arrive; a replay's preview shows the section the next capture takes.
    by_id("preview-toggle").click()
    wait.until(lambda b: int(b.find_element(By.ID, "preview-image").get_attribute("data-frames") or 0) >= 3)
    check(image_src("preview-image").startswith("data:image/jpeg"), "the preview is not a JPEG")
    previewed = int(by_id("preview-image").get_attribute("data-sequence"))
    shot("preview")
    by_id("preview-toggle").click()
    check(by_id("preview-toggle").text == "Live preview", by_id("preview-toggle").text)

    # Capture: the button adds a slice to the strip and to the store.
    before = len(api("ListSlices", {"session_id": SESSION})["slices"])
    wait.until(lambda b: len(b.find_elements(By.CSS_SELECTOR, "#strip figure")) == before)
    by_id("capture-one").click()
    wait.until(lambda b: len(b.find_elements(By.CSS_SELECTOR, "#strip figure")) == before + 1)
    stored = api("ListSlices", {"session_id": SESSION})["slices"]
    check(len(stored) == before + 1, f"{len(stored)} slices stored, expected {before + 1}")
    check(int(stored[-1]["sequence"]) == previewed,
          f"captured frame {stored[-1]['sequence']}, the preview showed {previewed}")
    wait.until(lambda b: "committed" in by_id("events").text)  # the live event stream
    shot("capture")

    # Segment: Otsu's suggestion first; moving the slider changes the overlay and the threshold.
    tab("segment")
    wait.until(lambda b: image_src("seg-image").startswith("data:image/png"))
    otsu = int(by_id("seg-image").get_attribute("data-threshold"))
    check("Otsu suggests" in by_id("seg-otsu").text, by_id("seg-otsu").text)
    first = image_src("seg-image")
    slider = by_id("seg-threshold")
    slider.send_keys(*([Keys.ARROW_RIGHT] * 25 if otsu < 200 else [Keys.ARROW_LEFT] * 25))
    wait.until(lambda b: int(b.find_element(By.ID, "seg-image").get_attribute("data-threshold")) != otsu)
    wait.until(lambda b: image_src("seg-image") != first)
    moved = int(by_id("seg-image").get_attribute("data-threshold"))
    check(abs(moved - otsu) == 25, f"threshold {otsu} -> {moved}, expected a move of 25")
    preview = api("PreviewSegmentation", {"session_id": SESSION, "index": 0,
                                          "parameters": {"threshold": moved, "disk_diameter": 3}})
    check(f"{preview['objects']} nuclei" in by_id("seg-stats").text,
          f"page {by_id('seg-stats').text!r}, daemon {preview['objects']} objects")
    shot("segment")

    # Zones: an outline drawn with four clicks and stored is the slice's stored outline.
    tab("zones")
    wait.until(lambda b: b.execute_script("return document.getElementById('zone-canvas').width") > 0)
    canvas = by_id("zone-canvas")
    w, h = canvas.size["width"], canvas.size["height"]
    for fx, fy in ((0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)):
        ActionChains(browser).move_to_element_with_offset(
            canvas, int(w * (fx - 0.5)), int(h * (fy - 0.5))).click().perform()
    by_id("zone-close").click()
    old_zoned = image_src("zone-result")
    by_id("zone-store").click()
    wait.until(lambda b: image_src("zone-result").startswith("data:image/png")
               and image_src("zone-result") != old_zoned)
    stored_zones = api("MapZones", {"session_id": SESSION, "index": 0})  # the stored outlines
    check(png_size(image_src("zone-result").split(",", 1)[1]) == png_size(stored_zones["zoned_png"]),
          "the page's zoned slice and the stored outlines' differ in size")
    shot("zones")

    # Register: three right-arrow nudges move the stored transform 3 px in x, by the expert.
    tab("register")
    wait.until(lambda b: image_src("reg-image").startswith("data:image/png"))
    wait.until(lambda b: b.find_elements(By.CSS_SELECTOR, "#reg-flagged li"))
    before = api("GetRegistration", {"session_id": SESSION, "index": 1})
    info = by_id("reg-info").text
    body = browser.find_element(By.TAG_NAME, "body")
    for _ in range(3):
        shown = by_id("reg-info").text
        body.send_keys(Keys.ARROW_RIGHT)
        wait.until(lambda b: b.find_element(By.ID, "reg-info").text != shown)
    after = api("GetRegistration", {"session_id": SESSION, "index": 1})
    tx0 = json.loads(before["transform_json"])["matrix"][0][2]
    tx1 = json.loads(after["transform_json"])["matrix"][0][2]
    check(abs(tx1 - tx0 - 3) < 1e-6, f"tx {tx0} -> {tx1}, expected +3")
    check(after["provenance"] == "manual", f"provenance {after['provenance']}")
    check(by_id("reg-info").text != info and "manual" in by_id("reg-info").text, by_id("reg-info").text)
    shot("register")

    # View: a drag orbits the volume; previews while dragging, a full render on release.
    tab("view")
    wait.until(lambda b: image_src("view-image").startswith("data:image/png"))
    wait.until(lambda b: "full" in b.find_element(By.ID, "view-info").text)
    image = by_id("view-image")
    start_src, start_azimuth = image_src("view-image"), float(image.get_attribute("data-azimuth"))
    frames0 = int(image.get_attribute("data-frames"))
    began = time.monotonic()
    drag = ActionChains(browser, duration=20).click_and_hold(image)
    for _ in range(20):
        drag.move_by_offset(5, 0)
    drag.release().perform()
    wait.until(lambda b: "full" in b.find_element(By.ID, "view-info").text
               and float(b.find_element(By.ID, "view-image").get_attribute("data-azimuth")) >= start_azimuth + 49)
    elapsed = time.monotonic() - began
    frames = int(image.get_attribute("data-frames")) - frames0
    check(image_src("view-image") != start_src, "the image did not change on a drag")
    check(frames >= 2, f"{frames} frames during the drag")
    print(f"view: {frames} frames in {elapsed:.2f} s during a 100 px drag "
          f"({frames / elapsed:.1f} fps)")
    # The classifier's parameters: the sliders start at the fitted classifier; moving one
    # renders with it (the daemon reports the classifier it used).
    fitted = json.loads(image.get_attribute("data-classifier"))["density"]
    check(by_id("view-fitted").text == "fitted to the volume", by_id("view-fitted").text)
    check(float(by_id("p-density_l_sup").get_attribute("value")) == round(fitted["l_sup"]),
          f"slider {by_id('p-density_l_sup').get_attribute('value')}, fitted {fitted['l_sup']}")
    by_id("p-density_l_sup").send_keys(*([Keys.ARROW_RIGHT] * 20))
    wanted = round(fitted["l_sup"]) + 20
    wait.until(lambda b: "full" in by_id("view-info").text
               and json.loads(by_id("view-image").get_attribute("data-classifier"))["density"]["l_sup"] == wanted)
    check(by_id("view-fitted").text == "as set", by_id("view-fitted").text)
    used = json.loads(image.get_attribute("data-classifier"))["density"]
    check(all(used[k] == fitted[k] for k in fitted if k != "l_sup"),
          f"what the slider did not move is not as fitted: {used} vs {fitted}")
    shot("view")
    browser.execute_script("fetch('/api/logout', {method: 'POST'})")

    # A viewer: the capture button is disabled, and the daemon refuses the call itself.
    browser.delete_all_cookies()
    login(VIEWER)
    tab("capture")
    check(not by_id("capture-one").is_enabled(), "a viewer's capture button is enabled")
    refused = browser.execute_async_script("""
        const [session, done] = arguments;
        (async () => {
            const csrf = await fetch('/api/whoami').then((r) => r.json()).then((w) => w.csrf);
            const r = await fetch('/api/v1/CaptureSlice', {method: 'POST',
                headers: {'Content-Type': 'application/json', 'X-Microvol-Csrf': csrf},
                body: JSON.stringify({session_id: session})});
            done([r.status, await r.json()]);
        })();""", SESSION)
    check(refused[0] == 403 and refused[1]["code"] == "PERMISSION_DENIED"
          and "operator" in refused[1]["message"], f"viewer capture: {refused}")
    count = len(api("ListSlices", {"session_id": SESSION})["slices"])
    check(count == len(stored), f"a viewer's refused capture changed the slices: {count}")
    print("ok")
finally:
    close(browser)
