// The browser interface end to end: tests/browser/web_ui_check.py drives a real headless
// Chromium through the page served by the real microvold (see that script for what it checks).
// Skips, saying why, where Chromium, chromedriver or Selenium is missing.

#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/web_daemon.h"

namespace microvol {
namespace {

using testing::WebDaemon;

TEST(WebUiTest, APersonCapturesSegmentsZonesRegistersAndOrbitsInChromium) {
    const auto tools = testing::runCommand(
        "test -x /usr/bin/chromium && test -x /usr/bin/chromedriver && "
        "/usr/bin/python3 -c 'import selenium'");
    if (tools.exitCode != 0) {
        GTEST_SKIP() << "chromium, chromium-driver or python3-selenium is not installed "
                        "(scripts/setup.sh installs them): "
                     << tools.output;
    }
    WebDaemon web(3);
    ASSERT_TRUE(web.ready());
    // Screenshots: docs/screenshots when MICROVOL_SCREENSHOTS names it (scripts/screenshots.sh),
    // else the test's scratch directory.
    const char* wanted = std::getenv("MICROVOL_SCREENSHOTS");
    const std::string shots = wanted != nullptr ? wanted : web.dir() / "screenshots";
    std::filesystem::create_directories(shots);
    const auto run = testing::runCommand(
        "HOME=" + web.dir().path().string() +
        " /usr/bin/python3 " MICROVOL_SOURCE_DIR "/tests/browser/web_ui_check.py " + web.url() +
        " " + WebDaemon::kOperatorToken + " " + WebDaemon::kViewerToken + " " +
        std::to_string(web.session()) + " " + shots);
    EXPECT_EQ(run.exitCode, 0) << run.output;
    EXPECT_NE(run.output.find("\nok"), std::string::npos) << run.output;
    std::cout << run.output;
    for (const char* screen :
         {"sessions", "preview", "capture", "segment", "zones", "register", "view"}) {
        EXPECT_TRUE(
            std::filesystem::exists(std::filesystem::path(shots) / (std::string(screen) + ".png")))
            << screen;
    }
}

}  // namespace
}  // namespace microvol
