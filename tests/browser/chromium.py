"""Debian's headless Chromium driven through chromedriver, for the browser test and the
interactivity benchmark. Everything goes through 127.0.0.1, never "localhost", which a minimal
system may not resolve (debootstrap's has no /etc/hosts): chromedriver is reached at the address,
and instead of letting it start Chromium (it then asks localhost for the DevTools endpoint),
Chromium is started here with its DevTools on 127.0.0.1 and chromedriver attaches to it."""

import os
import shutil
import subprocess
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common import utils

FLAGS = ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
         "--window-size=1400,1000")


class LoopbackService(Service):
    @property
    def service_url(self):
        return f"http://127.0.0.1:{self.port}"

    def is_connectable(self):
        return utils.is_connectable(self.port, "127.0.0.1")


def headless_chromium(timeout=60):
    """A WebDriver on a fresh Chromium (its own profile); close it with close()."""
    profile = tempfile.mkdtemp(prefix="microvol-chromium-")
    process = subprocess.Popen(
        ["/usr/bin/chromium", *FLAGS, "--remote-debugging-address=127.0.0.1",
         "--remote-debugging-port=0", f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    port_file = os.path.join(profile, "DevToolsActivePort")
    deadline = time.monotonic() + timeout
    # Chromium writes the port it chose into this file once DevTools listens.
    while not (os.path.exists(port_file) and open(port_file).read().strip()):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            shutil.rmtree(profile, ignore_errors=True)
            raise RuntimeError("chromium did not start its DevTools endpoint")
        time.sleep(0.05)
    options = webdriver.ChromeOptions()
    options.debugger_address = "127.0.0.1:" + open(port_file).read().split()[0]
    driver = webdriver.Chrome(service=LoopbackService("/usr/bin/chromedriver"), options=options)
    driver.microvol_process, driver.microvol_profile = process, profile
    return driver


def close(driver):
    """Ends the WebDriver session and the Chromium it attached to."""
    try:
        driver.quit()
    finally:
        driver.microvol_process.kill()
        driver.microvol_process.wait()
        shutil.rmtree(driver.microvol_profile, ignore_errors=True)
