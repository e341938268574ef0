"""Interactivity of the browser interface, in headless Chromium against the real microvold
(bench/web_view_bench.sh starts it with a session of the bundled series): frames per second of
the 3D view during a scripted drag (preview renders while dragging, at the page's 512x512), the
time from a render request to its image on the page, and the camera preview's frame rate and
latency (the frame's capture time to its arrival in the page). Prints one JSON object.

usage: web_view_bench.py URL TOKEN SESSION [DRAG_SECONDS]
"""

import json
import os
import statistics
import sys
import time

from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "browser"))
from chromium import close, headless_chromium  # noqa: E402

url, token, session = sys.argv[1:4]
drag_seconds = float(sys.argv[4]) if len(sys.argv) > 4 else 4.0

browser = headless_chromium()
wait = WebDriverWait(browser, 120)
by_id = lambda name: browser.find_element(By.ID, name)


def percentile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))] if values else None


try:
    browser.get(url)
    by_id("token").send_keys(token + Keys.ENTER)
    wait.until(lambda b: by_id("tabs").is_displayed())
    browser.execute_script("document.getElementById('session').value = arguments[0];"
                           "document.getElementById('session').dispatchEvent(new Event('change'));",
                           session)
    browser.find_element(By.CSS_SELECTOR, '#tabs button[data-tab="view"]').click()
    wait.until(lambda b: "full" in by_id("view-info").text)
    image = by_id("view-image")
    browser.execute_script("window.microvolStats.previewRenderMs.length = 0;"
                           "window.microvolStats.fullRenderMs.length = 0")

    # The drag: a move every 20 ms for drag_seconds (a person's steady orbit), then the release.
    steps = int(drag_seconds / 0.02)
    drag = ActionChains(browser, duration=20).click_and_hold(image)
    for k in range(steps):
        drag.move_by_offset(2 if (k // 100) % 2 == 0 else -2, 0)
    began = time.monotonic()
    drag.release().perform()
    elapsed = time.monotonic() - began
    wait.until(lambda b: b.execute_script("return window.microvolStats.fullRenderMs.length") > 0)
    previews = browser.execute_script("return window.microvolStats.previewRenderMs.slice()")
    full = browser.execute_script("return window.microvolStats.fullRenderMs.slice()")

    # The camera preview at the page's 10 frames/s for a few seconds.
    browser.find_element(By.CSS_SELECTOR, '#tabs button[data-tab="capture"]').click()
    by_id("preview-toggle").click()
    wait.until(lambda b: int(by_id("preview-image").get_attribute("data-frames") or 0) >= 1)
    browser.execute_script("window.microvolStats.previewLatencyMs.length = 0")
    p0, t0 = int(by_id("preview-image").get_attribute("data-frames")), time.monotonic()
    time.sleep(drag_seconds)  # a measuring window, not a synchronisation
    preview_fps = (int(by_id("preview-image").get_attribute("data-frames")) - p0) / (
        time.monotonic() - t0)
    latencies = browser.execute_script("return window.microvolStats.previewLatencyMs.slice()")
    by_id("preview-toggle").click()

    print(json.dumps({
        "drag_seconds": round(elapsed, 2),
        "view_fps_during_drag": round(len(previews) / elapsed, 1),
        "preview_render_ms_median": round(statistics.median(previews), 1),
        "preview_render_ms_p90": round(percentile(previews, 0.9), 1),
        "full_render_on_release_ms": round(full[-1], 1),
        "preview_fps": round(preview_fps, 1),
        "preview_latency_ms_median": round(statistics.median(latencies), 1),
        "preview_latency_ms_p90": round(percentile(latencies, 0.9), 1),
    }))
finally:
    close(browser)
