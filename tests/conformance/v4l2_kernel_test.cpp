// The conformance suite for the V4L2 driver against a real kernel: Debian's own kernel under
// qemu with its stock vivid module (tests/kernel/run-in-vm.sh builds the VM and runs this
// statically linked binary inside it). Outside the VM there is no /dev/video0 and every case
// skips with that reason. vivid is loaded with one device whose only node is video capture,
// and one webcam input; its test pattern is what the format checks compare.

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "drivers/v4l2/v4l2_driver.h"
#include "tests/conformance/camera_conformance.h"

namespace microvol::drivers {
namespace {

using conformance::Backend;
using conformance::CameraConformance;
using conformance::DriverCase;
using std::chrono::milliseconds;

constexpr const char* kNode = "/dev/video0";
constexpr const char* kVividSysfs = "/sys/bus/platform/drivers/vivid/";
constexpr milliseconds kTimeout{2000};

const Driver& v4l2Driver() {
    static const auto driver = makeV4l2Driver();
    return *driver;
}

Result<std::unique_ptr<Camera>> openV4l2(const std::string& uri) {
    constexpr std::string_view kScheme = "v4l2:";
    if (!uri.starts_with(kScheme)) {
        return fail(ErrorCode::InvalidArgument, "not a v4l2 URI: {}", uri);
    }
    return v4l2Driver().open(std::string_view(uri).substr(kScheme.size()));
}

bool writeSysfs(const std::string& file, const std::string& value) {
    std::ofstream out(std::string(kVividSysfs) + file);
    out << value;
    out.flush();
    return static_cast<bool>(out);
}

std::string unavailableHere() {
    if (::access(kNode, F_OK) != 0) {
        return std::string("no ") + kNode +
               ": this test runs inside the qemu VM with vivid (ctest -L kernel)";
    }
    if (::access(kVividSysfs, F_OK) != 0) {
        return std::string(kNode) + " is not vivid's (no " + kVividSysfs + ")";
    }
    return {};
}

// vivid as a camera that can be unplugged: unbinding its platform driver unregisters the video
// node exactly as a USB disconnect does (open descriptors get ENODEV), binding brings it back.
class VividBackend final : public Backend {
  public:
    std::string unavailableReason() override { return unavailableHere(); }
    std::string uri() override { return std::string("v4l2:") + kNode; }
    Result<std::unique_ptr<Camera>> open(const std::string& uri) override { return openV4l2(uri); }
    void disconnect() override { EXPECT_TRUE(writeSysfs("unbind", "vivid.0")); }
    void reconnect() override {
        ASSERT_TRUE(writeSysfs("bind", "vivid.0"));
        // devtmpfs creates the node before bind returns; poll briefly for it all the same.
        for (int attempt = 0; attempt < 100 && ::access(kNode, F_OK) != 0; ++attempt) {
            std::this_thread::sleep_for(milliseconds(10));
        }
    }
    // vivid under TCG emulation cannot keep up with 30+ fps and skips frames (as sequence gaps,
    // correctly reported, but the suite checks a gap-free run).
    double frameRate() override { return 10; }
};

Backend* vividBackend() {
    static VividBackend backend;
    return &backend;
}

INSTANTIATE_TEST_SUITE_P(Kernel, CameraConformance,
                         ::testing::Values(DriverCase{"v4l2", vividBackend}),
                         [](const auto& instance) { return std::string(instance.param.name); });

// 320x180, one of the webcam input's own sizes.
CameraConfig smallConfig(PixelFormat format, double frameRate) {
    CameraConfig config;
    config.format = format;
    config.width = 320;
    config.height = 180;
    config.frameRate = frameRate;
    return config;
}

class Vivid : public ::testing::Test {
  protected:
    void SetUp() override {
        if (const auto reason = unavailableHere(); !reason.empty()) {
            GTEST_SKIP() << reason;
        }
    }

    // One frame of `format` at 320x180 through the wire format `source` ("" = driver's choice).
    static Frame grabOne(PixelFormat format, const std::string& source) {
        auto camera =
            openV4l2(std::string("v4l2:") + kNode + (source.empty() ? "" : "?source=" + source));
        EXPECT_TRUE(camera) << camera.error().message();
        if (!camera) {
            return *Frame::create(format, 1, 1);
        }
        CameraConfig config = smallConfig(format, 10);
        EXPECT_EQ((*camera)->validate(config), ConfigStatus::Valid);
        EXPECT_TRUE((*camera)->configure(config));
        EXPECT_TRUE((*camera)->start());
        auto frame = (*camera)->grab(kTimeout);
        EXPECT_TRUE(frame) << frame.error().message();
        return frame ? std::move(*frame) : *Frame::create(format, 1, 1);
    }
};

// Mean absolute difference per sample between two frames of one layout.
double meanAbsoluteDifference(const Frame& a, const Frame& b) {
    double sum = 0;
    const auto x = a.bytes();
    const auto y = b.bytes();
    for (std::size_t i = 0; i < x.size(); ++i) {
        sum += std::abs(int(x[i]) - int(y[i]));
    }
    return sum / double(x.size());
}

// Purpose: each wire format vivid streams arrives in the PixelFormat it maps to, at the size
// asked for, with content (vivid's colour bars are not flat). Example failure: a stride or
// bytes-per-pixel slip that leaves the lower half of the frame black.
TEST_F(Vivid, EveryWireFormatDelivers) {
    struct Case {
        PixelFormat format;
        const char* source;
        int significantBits;
    };
    for (const Case& c : {Case{PixelFormat::Mono8, "GREY", 8}, Case{PixelFormat::Mono16, "Y16", 16},
                          Case{PixelFormat::RGB8, "RGB3", 8}, Case{PixelFormat::RGB8, "YUYV", 8},
                          Case{PixelFormat::Mono8, "YUYV", 8}}) {
        SCOPED_TRACE(std::string(pixelFormatName(c.format)) + " from " + c.source);
        const Frame frame = grabOne(c.format, c.source);
        ASSERT_EQ(frame.format(), c.format);
        ASSERT_EQ(frame.width(), 320);
        ASSERT_EQ(frame.height(), 180);
        EXPECT_EQ(frame.significantBits(), c.significantBits);
        const auto bytes = frame.bytes();
        const auto [lo, hi] = std::minmax_element(bytes.begin(), bytes.end());
        EXPECT_GT(int(*hi) - int(*lo), 100) << "flat frame";
        // The bottom row is as bright as the top one (bars run top to bottom).
        const std::uint8_t* top = frame.row(4);
        const std::uint8_t* bottom = frame.row(frame.height() - 1);
        double topSum = 0;
        double bottomSum = 0;
        for (std::size_t i = 0; i < frame.stride(); ++i) {
            topSum += top[i];
            bottomSum += bottom[i];
        }
        EXPECT_NEAR(bottomSum / topSum, 1.0, 0.2);
    }
}

// Purpose: YUYV (unpacked by libv4lconvert, expanded from studio range with BT.601 by
// ycbcr.h) agrees with the kernel's own rendering of the same test pattern in RGB24, and its
// luma with the BT.601 luma of that RGB24 frame: independent paths to one picture. Example
// failure: studio range taken as full (black arrives as 16), Cb and Cr swapped, the luma
// plane read at the wrong pitch.
TEST_F(Vivid, ConvertedYuyvMatchesTheKernelsRgb) {
    const Frame rgb = grabOne(PixelFormat::RGB8, "RGB3");
    const Frame rgbFromYuyv = grabOne(PixelFormat::RGB8, "YUYV");
    const Frame lumaFromYuyv = grabOne(PixelFormat::Mono8, "YUYV");
    ASSERT_EQ(rgb.bytes().size(), rgbFromYuyv.bytes().size());
    auto luma = *Frame::create(PixelFormat::Mono8, rgb.width(), rgb.height());
    for (int y = 0; y < rgb.height(); ++y) {
        for (int x = 0; x < rgb.width(); ++x) {
            const std::uint8_t* p = rgb.row(y) + 3 * x;
            luma.row(y)[x] =
                static_cast<std::uint8_t>(std::lround(0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]));
        }
    }
    // Bounds: 4:2:0 chroma blurs each of the 8 bar edges over a pixel or two, codes are rounded
    // twice, and vivid's on-screen text changes between frames.
    const double rgbDifference = meanAbsoluteDifference(rgb, rgbFromYuyv);
    const double lumaDifference = meanAbsoluteDifference(luma, lumaFromYuyv);
    std::cout << "[ COMPARE  ] mean |RGB24 - RGB(YUYV)| = " << rgbDifference
              << ", mean |luma601(RGB24) - luma(YUYV)| = " << lumaDifference << " levels\n";
    EXPECT_LT(rgbDifference, 1.5);
    EXPECT_LT(lumaDifference, 1.0);
    // Black stays black and 75 % white stays 191 (the bars' levels), not 16 and 179.
    EXPECT_NEAR(rgbFromYuyv.row(rgb.height() / 2)[3 * (rgb.width() - 10)], 0, 2);
    EXPECT_NEAR(rgbFromYuyv.row(4)[3 * 10], 191, 2);
}

// Purpose: S_PARM sets the rate the kernel then streams at: kernel timestamps of frames at
// 25 fps are 40 ms apart (measured over sequence numbers, so a dropped frame does not skew it).
// Example failure: the rate request ignored and vivid left at its 5 fps default.
TEST_F(Vivid, FrameRateIsSetAndKept) {
    auto camera = openV4l2(std::string("v4l2:") + kNode);
    ASSERT_TRUE(camera) << camera.error().message();
    ASSERT_TRUE((*camera)->configure(smallConfig(PixelFormat::Mono8, 25)));
    EXPECT_DOUBLE_EQ((*camera)->config().frameRate, 25.0);
    ASSERT_TRUE((*camera)->start());
    auto first = (*camera)->grab(kTimeout);
    ASSERT_TRUE(first) << first.error().message();
    Result<Frame> last = first;
    for (int i = 0; i < 12; ++i) {
        last = (*camera)->grab(kTimeout);
        ASSERT_TRUE(last) << last.error().message();
    }
    const double seconds =
        std::chrono::duration<double>(last->timestamp - first->timestamp).count();
    const double period = seconds / double(last->sequence - first->sequence);
    EXPECT_NEAR(period, 0.040, 0.008) << "kernel timestamps say " << 1 / period << " fps";
}

// Purpose: in software-trigger mode a frame is delivered only for a trigger, and it was exposed
// after the trigger (the emulation discards the frames streamed in between).
TEST_F(Vivid, TriggeredFrameIsExposedAfterTheTrigger) {
    auto camera = openV4l2(std::string("v4l2:") + kNode);
    ASSERT_TRUE(camera) << camera.error().message();
    CameraConfig config = smallConfig(PixelFormat::Mono8, 25);
    config.softwareTrigger = true;
    ASSERT_TRUE((*camera)->configure(config));
    ASSERT_TRUE((*camera)->start());
    for (int i = 0; i < 3; ++i) {
        EXPECT_EQ((*camera)->grab(milliseconds(150)).error().code(), ErrorCode::Timeout);
        const auto triggered = std::chrono::system_clock::now();
        ASSERT_TRUE((*camera)->trigger());
        auto frame = (*camera)->grab(kTimeout);
        ASSERT_TRUE(frame) << frame.error().message();
        // 2 ms of slack: the kernel's monotonic stamp is carried over to the wall clock.
        EXPECT_GE(frame->timestamp, triggered - milliseconds(2));
        EXPECT_EQ(frame->sequence, static_cast<std::uint64_t>(i));
    }
    EXPECT_EQ((*camera)->counters().sequenceGaps, 0u);
}

// Purpose: gain reaches the device's V4L2_CID_GAIN (read back through a second descriptor),
// a value beyond the control's range is adjusted to its end, and exposure, which vivid has no
// control for, is adjusted to 0 rather than silently ignored.
TEST_F(Vivid, ControlsAreAppliedOrAdjusted) {
    auto camera = openV4l2(std::string("v4l2:") + kNode);
    ASSERT_TRUE(camera) << camera.error().message();
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.gainDb = 1000;
    config.exposureUs = 10000;
    ASSERT_EQ((*camera)->validate(config), ConfigStatus::Adjusted);
    v4l2_queryctrl range{};
    range.id = V4L2_CID_GAIN;
    const int probe = ::open(kNode, O_RDWR);
    ASSERT_GE(probe, 0);
    ASSERT_EQ(::ioctl(probe, VIDIOC_QUERYCTRL, &range), 0) << "vivid has a gain control";
    EXPECT_EQ(config.gainDb, range.maximum);
    EXPECT_EQ(config.exposureUs, 0.0);
    config.gainDb = range.minimum + 7;
    ASSERT_TRUE((*camera)->configure(config));
    v4l2_control gain{};
    gain.id = V4L2_CID_GAIN;
    ASSERT_EQ(::ioctl(probe, VIDIOC_G_CTRL, &gain), 0);
    EXPECT_EQ(gain.value, range.minimum + 7);
    ::close(probe);
}

// Purpose: what enumerate reports for the node and what the camera describes agree.
TEST_F(Vivid, EnumerateListsTheCaptureNode) {
    const auto cameras = v4l2Driver().enumerate();
    ASSERT_EQ(cameras.size(), 1u);
    EXPECT_EQ(cameras[0].uri, std::string("v4l2:") + kNode);
    EXPECT_NE(cameras[0].model.find("vivid"), std::string::npos) << cameras[0].model;
    EXPECT_EQ(cameras[0].formats.size(), 3u);  // Mono8, Mono16, RGB8
    EXPECT_GT(cameras[0].maxWidth, 320);
}

}  // namespace
}  // namespace microvol::drivers
