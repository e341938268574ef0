#include "drivers/v4l2/v4l2_driver.h"

#include <libv4lconvert.h>
#include <poll.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>

#include "drivers/v4l2/v4l2_device.h"
#include "drivers/v4l2/ycbcr_decoder.h"

namespace microvol::drivers {

namespace {

using v4l2::Device;
using v4l2::FrameSize;

// Mono16 frames are native-endian and V4L2's Y10/Y12/Y16 are little-endian: copied as they are.
static_assert(std::endian::native == std::endian::little, "the V4L2 driver assumes little-endian");

constexpr std::uint32_t kBufferCount = 6;
constexpr double kRateTolerance = 1e-3;

// Wire formats copied without conversion, in order of preference for their PixelFormat.
struct DirectFormat {
    std::uint32_t fourcc;
    PixelFormat format;
    int significantBits;
};
constexpr DirectFormat kDirectFormats[] = {
    {V4L2_PIX_FMT_Y16, PixelFormat::Mono16, 16}, {V4L2_PIX_FMT_Y12, PixelFormat::Mono16, 12},
    {V4L2_PIX_FMT_Y10, PixelFormat::Mono16, 10}, {V4L2_PIX_FMT_GREY, PixelFormat::Mono8, 8},
    {V4L2_PIX_FMT_RGB24, PixelFormat::RGB8, 8},
};

// Y'CbCr wire formats: libv4lconvert unpacks or decodes them into planar YUV 4:2:0, and
// ycbcr.h turns that into luma (Mono8) or RGB8 with the format's own colorimetry.
constexpr std::uint32_t kConvertibleFormats[] = {
    V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_UYVY, V4L2_PIX_FMT_YVYU,   V4L2_PIX_FMT_MJPEG,
    V4L2_PIX_FMT_JPEG, V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUV420,
};

bool contains(const auto& range, std::uint32_t value) {
    return std::find(std::begin(range), std::end(range), value) != std::end(range);
}

// How one configuration is captured: the wire format and size, and what becomes of it.
struct CapturePlan {
    std::uint32_t source = 0;
    FrameSize size;
    PixelFormat format = PixelFormat::Mono8;
    int significantBits = 8;
    bool converted = false;  // false: copied as it is; true: through libv4lconvert's YUV420
};

std::int32_t snapToControl(double value, const v4l2::IntegerControl& control) {
    const double steps = std::round((value - control.minimum) / control.step);
    const double snapped = control.minimum + steps * control.step;
    return static_cast<std::int32_t>(
        std::clamp(snapped, double(control.minimum), double(control.maximum)));
}

std::chrono::system_clock::time_point wallClockOf(const timeval& monotonic) {
    timespec now{};
    ::clock_gettime(CLOCK_MONOTONIC, &now);
    const auto age = std::chrono::seconds(now.tv_sec - monotonic.tv_sec) +
                     std::chrono::nanoseconds(now.tv_nsec - monotonic.tv_usec * 1000L);
    return std::chrono::system_clock::now() -
           std::chrono::duration_cast<std::chrono::system_clock::duration>(age);
}

bool isAfter(const timeval& frame, const timespec& trigger) {
    return frame.tv_sec > trigger.tv_sec ||
           (frame.tv_sec == trigger.tv_sec && frame.tv_usec * 1000L >= trigger.tv_nsec);
}

// The wire format and conversion that deliver `format`, if the device can.
std::optional<CapturePlan> v4l2SourceFor(const Device& device, v4lconvert_data* converter,
                                         std::uint32_t forcedSource, FrameSize largest,
                                         PixelFormat format) {
    const auto offered = device.formats();
    for (const auto& direct : kDirectFormats) {
        if (direct.format == format && contains(offered, direct.fourcc) &&
            (forcedSource == 0 || forcedSource == direct.fourcc)) {
            return CapturePlan{direct.fourcc, {}, format, direct.significantBits, false};
        }
    }
    if (format == PixelFormat::Mono16) {
        return std::nullopt;  // widening 8-bit data would invent precision
    }
    std::uint32_t source = forcedSource;
    if (source == 0) {
        // libv4lconvert knows which native format serves best (e.g. MJPG over YUYV at high
        // resolutions).
        v4l2_format wanted{};
        wanted.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        wanted.fmt.pix.pixelformat = V4L2_PIX_FMT_YUV420;
        wanted.fmt.pix.width = static_cast<std::uint32_t>(largest.width);
        wanted.fmt.pix.height = static_cast<std::uint32_t>(largest.height);
        v4l2_format native{};
        if (v4lconvert_try_format(converter, &wanted, &native) != 0) {
            return std::nullopt;
        }
        source = native.fmt.pix.pixelformat;
    }
    if (!contains(offered, source) || !contains(kConvertibleFormats, source)) {
        return std::nullopt;
    }
    return CapturePlan{source, {}, format, 8, true};
}

class V4l2Camera final : public Camera {
  public:
    V4l2Camera(CameraInfo info, Device device, v4lconvert_data* converter,
               std::uint32_t forcedSource)
        : Camera(std::move(info)),
          device_(std::move(device)),
          converter_(converter),
          forcedSource_(forcedSource) {}

    ~V4l2Camera() override {
        releaseBuffers();
        v4lconvert_destroy(converter_);
    }

    std::optional<CapturePlan> sourceFor(PixelFormat format) const {
        return v4l2SourceFor(device_, converter_, forcedSource_,
                             {info().maxWidth, info().maxHeight}, format);
    }

  protected:
    ConfigStatus validateDevice(CameraConfig& config) const override { return plan(config).first; }

    Status configureDevice(const CameraConfig& requested) override {
        CameraConfig config = requested;
        auto [status, chosen] = plan(config);
        if (status == ConfigStatus::Invalid) {
            return fail(ErrorCode::InvalidArgument, "{}: the device cannot capture {}", info().uri,
                        pixelFormatName(requested.format));
        }
        v4l2_format wire{};
        wire.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        wire.fmt.pix.pixelformat = chosen.source;
        wire.fmt.pix.width = static_cast<std::uint32_t>(chosen.size.width);
        wire.fmt.pix.height = static_cast<std::uint32_t>(chosen.size.height);
        wire.fmt.pix.field = V4L2_FIELD_NONE;
        if (auto ok = device_.control(VIDIOC_S_FMT, &wire, "VIDIOC_S_FMT"); !ok) {
            return ok;
        }
        if (wire.fmt.pix.pixelformat != chosen.source ||
            static_cast<int>(wire.fmt.pix.width) != chosen.size.width ||
            static_cast<int>(wire.fmt.pix.height) != chosen.size.height) {
            return fail(ErrorCode::Internal,
                        "{}: S_FMT gave {} {}x{} after TRY_FMT promised {} {}x{}", info().uri,
                        v4l2::fourccName(wire.fmt.pix.pixelformat), wire.fmt.pix.width,
                        wire.fmt.pix.height, v4l2::fourccName(chosen.source), chosen.size.width,
                        chosen.size.height);
        }
        wire_ = wire;
        decoder_.reset();
        if (chosen.converted) {
            decoder_.emplace(converter_, wire);
        }
        if (auto ok = applyFrameRate(config.frameRate); !ok) {
            return ok;
        }
        if (auto ok = applyControls(config); !ok) {
            return ok;
        }
        plan_ = chosen;
        return {};
    }

    Status startDevice() override {
        v4l2_requestbuffers request{};
        request.count = kBufferCount;
        request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        request.memory = V4L2_MEMORY_MMAP;
        if (auto ok = device_.control(VIDIOC_REQBUFS, &request, "VIDIOC_REQBUFS"); !ok) {
            return ok;
        }
        for (std::uint32_t index = 0; index < request.count; ++index) {
            v4l2_buffer buffer{};
            buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
            buffer.memory = V4L2_MEMORY_MMAP;
            buffer.index = index;
            if (auto ok = device_.control(VIDIOC_QUERYBUF, &buffer, "VIDIOC_QUERYBUF"); !ok) {
                releaseBuffers();
                return ok;
            }
            void* start = ::mmap(nullptr, buffer.length, PROT_READ | PROT_WRITE, MAP_SHARED,
                                 device_.fd(), buffer.m.offset);
            if (start == MAP_FAILED) {
                releaseBuffers();
                return fail(ErrorCode::Io, "{}: mmap of buffer {} failed: {}", info().uri, index,
                            std::strerror(errno));
            }
            mapped_.push_back({static_cast<std::uint8_t*>(start), buffer.length});
            if (auto ok = device_.control(VIDIOC_QBUF, &buffer, "VIDIOC_QBUF"); !ok) {
                releaseBuffers();
                return ok;
            }
        }
        int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (auto ok = device_.control(VIDIOC_STREAMON, &type, "VIDIOC_STREAMON"); !ok) {
            releaseBuffers();
            return ok;
        }
        streaming_ = true;
        sequenceBase_ = 0;
        lastRawSequence_.reset();
        triggers_.clear();
        triggered_ = 0;
        return {};
    }

    void stopDevice() override { releaseBuffers(); }

    Status triggerDevice() override {
        timespec now{};
        ::clock_gettime(CLOCK_MONOTONIC, &now);
        triggers_.push_back(now);
        return {};
    }

    Result<Frame> grabDevice(std::chrono::milliseconds timeout) override {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        for (;;) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                deadline - std::chrono::steady_clock::now());
            pollfd waiting{device_.fd(), POLLIN, 0};
            const int ready =
                ::poll(&waiting, 1, static_cast<int>(std::max<long>(0, left.count())));
            if (ready < 0 && errno == EINTR) {
                continue;
            }
            if (ready == 0) {
                return fail(ErrorCode::Timeout, "{}: no frame within {} ms", info().uri,
                            timeout.count());
            }
            v4l2_buffer buffer{};
            buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
            buffer.memory = V4L2_MEMORY_MMAP;
            auto dequeued = device_.tryControl(VIDIOC_DQBUF, &buffer, "VIDIOC_DQBUF");
            if (!dequeued) {
                return deviceLostOr(dequeued.error());
            }
            if (!*dequeued) {
                continue;  // woken without a buffer ready
            }
            auto frame = deliver(buffer);
            if (auto ok = device_.control(VIDIOC_QBUF, &buffer, "VIDIOC_QBUF"); !ok) {
                return deviceLostOr(ok.error());
            }
            if (frame || frame.error().code() != ErrorCode::Cancelled) {
                return frame;
            }
            // Cancelled: a frame exposed before the pending trigger (software-trigger mode).
        }
    }

  private:
    struct Mapping {
        std::uint8_t* start;
        std::size_t length;
    };

    // Everything validate() decides, shared with configure() so the two cannot disagree.
    std::pair<ConfigStatus, CapturePlan> plan(CameraConfig& config) const {
        ConfigStatus status = ConfigStatus::Valid;
        auto chosen = sourceFor(config.format);
        for (const PixelFormat fallback : {PixelFormat::Mono8, PixelFormat::RGB8}) {
            if (!chosen) {
                chosen = sourceFor(fallback);
                status = ConfigStatus::Adjusted;
            }
        }
        if (!chosen) {
            return {ConfigStatus::Invalid, {}};
        }
        config.format = chosen->format;
        // Size: 0 means the largest; one side given keeps the sensor's aspect ratio.
        const FrameSize largest = device_.largestSize(chosen->source);
        if (largest.width <= 0 || largest.height <= 0) {
            return {ConfigStatus::Invalid, {}};
        }
        long width = config.width;
        long height = config.height;
        if (width == 0 && height == 0) {
            width = largest.width;
            height = largest.height;
        } else if (width == 0) {
            width = std::max(1L, height * largest.width / largest.height);
        } else if (height == 0) {
            height = std::max(1L, width * largest.height / largest.width);
        }
        v4l2_format trial{};
        trial.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        trial.fmt.pix.pixelformat = chosen->source;
        trial.fmt.pix.width = static_cast<std::uint32_t>(std::min<long>(width, kMaxImageSide));
        trial.fmt.pix.height = static_cast<std::uint32_t>(std::min<long>(height, kMaxImageSide));
        trial.fmt.pix.field = V4L2_FIELD_NONE;
        if (!device_.control(VIDIOC_TRY_FMT, &trial, "VIDIOC_TRY_FMT") ||
            trial.fmt.pix.pixelformat != chosen->source) {
            return {ConfigStatus::Invalid, {}};
        }
        chosen->size = {static_cast<int>(trial.fmt.pix.width),
                        static_cast<int>(trial.fmt.pix.height)};
        if ((config.width != 0 && config.width != chosen->size.width) ||
            (config.height != 0 && config.height != chosen->size.height)) {
            status = ConfigStatus::Adjusted;
        }
        config.width = chosen->size.width;
        config.height = chosen->size.height;
        // Frame rate: the nearest enumerated one; 0 asks for the fastest.
        const auto rates = device_.frameRates(chosen->source, chosen->size);
        if (!rates.empty()) {
            double best = rates.front();
            if (config.frameRate > 0) {
                for (const double rate : rates) {
                    if (std::abs(rate - config.frameRate) < std::abs(best - config.frameRate)) {
                        best = rate;
                    }
                }
                if (std::abs(best - config.frameRate) > kRateTolerance * config.frameRate) {
                    status = ConfigStatus::Adjusted;
                }
            }
            config.frameRate = best;
        }
        if (!adjustControl(config.exposureUs, V4L2_CID_EXPOSURE_ABSOLUTE, 100.0)) {
            status = ConfigStatus::Adjusted;
        }
        if (!adjustControl(config.gainDb, V4L2_CID_GAIN, 1.0)) {
            status = ConfigStatus::Adjusted;
        }
        return {status, *chosen};
    }

    // Snaps `value` (in units of `unit` per control step) to the control's range; false when it
    // had to change. 0 leaves the device's own setting.
    bool adjustControl(double& value, std::uint32_t id, double unit) const {
        if (value == 0) {
            return true;
        }
        const auto control = device_.integerControl(id);
        const double wanted = value;
        value = control ? snapToControl(value / unit, *control) * unit : 0.0;
        return std::abs(value - wanted) <= 1e-9 * std::abs(wanted);
    }

    Status applyFrameRate(double frameRate) {
        v4l2_streamparm parameters{};
        parameters.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (frameRate <= 0 || !device_.control(VIDIOC_G_PARM, &parameters, "VIDIOC_G_PARM") ||
            (parameters.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) == 0) {
            return {};
        }
        // A rational interval exact for integer and NTSC-style (30000/1001) rates.
        parameters.parm.capture.timeperframe.numerator = 1000;
        parameters.parm.capture.timeperframe.denominator =
            static_cast<std::uint32_t>(std::lround(frameRate * 1000));
        return device_.control(VIDIOC_S_PARM, &parameters, "VIDIOC_S_PARM");
    }

    Status applyControls(const CameraConfig& config) {
        if (config.exposureUs > 0) {
            if (device_.integerControl(V4L2_CID_EXPOSURE_AUTO)) {
                if (auto ok = device_.setControl(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL);
                    !ok) {
                    return ok;
                }
            }
            if (auto ok = device_.setControl(
                    V4L2_CID_EXPOSURE_ABSOLUTE,
                    static_cast<std::int32_t>(std::lround(config.exposureUs / 100)));
                !ok) {
                return ok;
            }
        }
        if (config.gainDb != 0) {
            if (device_.integerControl(V4L2_CID_AUTOGAIN)) {
                if (auto ok = device_.setControl(V4L2_CID_AUTOGAIN, 0); !ok) {
                    return ok;
                }
            }
            if (auto ok = device_.setControl(V4L2_CID_GAIN,
                                             static_cast<std::int32_t>(std::lround(config.gainDb)));
                !ok) {
                return ok;
            }
        }
        return {};
    }

    // Turns one dequeued buffer into a frame. Cancelled means "not wanted, skip it".
    Result<Frame> deliver(const v4l2_buffer& buffer) {
        const std::uint64_t sequence = unwrapSequence(buffer.sequence);
        const bool monotonic =
            (buffer.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        std::uint64_t delivered = sequence;
        if (config().softwareTrigger) {
            if (triggers_.empty() || (monotonic && !isAfter(buffer.timestamp, triggers_.front()))) {
                return fail(ErrorCode::Cancelled, "exposed before the trigger");
            }
            triggers_.pop_front();
            delivered = triggered_++;
        }
        if ((buffer.flags & V4L2_BUF_FLAG_ERROR) != 0) {
            return fail(ErrorCode::DataLoss, "{}: frame {} flagged corrupt by the driver",
                        info().uri, sequence);
        }
        if (buffer.index >= mapped_.size() || buffer.bytesused > mapped_[buffer.index].length) {
            return fail(ErrorCode::Internal, "{}: buffer {} is not one of ours", info().uri,
                        buffer.index);
        }
        const std::uint8_t* data = mapped_[buffer.index].start;
        const int width = plan_.size.width;
        const int height = plan_.size.height;
        auto frame = Frame::create(plan_.format, width, height, plan_.significantBits);
        if (!frame) {
            return frame;
        }
        if (!plan_.converted) {
            const std::size_t rowBytes = frame->stride();
            const std::size_t pitch = wire_.fmt.pix.bytesperline;
            if (buffer.bytesused < pitch * (height - 1) + rowBytes) {
                return fail(ErrorCode::DataLoss, "{}: frame {} is short: {} bytes for {}x{} {}",
                            info().uri, sequence, buffer.bytesused, width, height,
                            v4l2::fourccName(plan_.source));
            }
            for (int y = 0; y < height; ++y) {
                std::memcpy(frame->row(y), data + pitch * y, rowBytes);
            }
        } else {
            if (auto ok = decoder_->decode({data, buffer.bytesused}, *frame); !ok) {
                return tl::unexpected(
                    ok.error().withContext(fmt::format("{}: frame {}", info().uri, sequence)));
            }
        }
        frame->sequence = delivered;
        frame->timestamp =
            monotonic ? wallClockOf(buffer.timestamp) : std::chrono::system_clock::now();
        return frame;
    }

    // V4L2 sequence numbers are 32-bit: unwrap them into Frame's 64-bit sequence.
    std::uint64_t unwrapSequence(std::uint32_t raw) {
        if (lastRawSequence_ && raw < *lastRawSequence_) {
            sequenceBase_ += std::uint64_t{1} << 32;
        }
        lastRawSequence_ = raw;
        return sequenceBase_ + raw;
    }

    // After a failed ioctl: Unavailable if the device itself is gone, else the original error.
    Result<Frame> deviceLostOr(const Error& error) const {
        v4l2_capability capability{};
        const auto probe = device_.control(VIDIOC_QUERYCAP, &capability, "VIDIOC_QUERYCAP");
        if (error.code() == ErrorCode::Unavailable ||
            (!probe && probe.error().code() == ErrorCode::Unavailable)) {
            return fail(ErrorCode::Unavailable, "{}: camera disconnected", info().uri);
        }
        return tl::unexpected(error);
    }

    void releaseBuffers() {
        if (streaming_) {
            int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
            (void)device_.control(VIDIOC_STREAMOFF, &type, "VIDIOC_STREAMOFF");
            streaming_ = false;
        }
        for (const auto& mapping : mapped_) {
            ::munmap(mapping.start, mapping.length);
        }
        if (!mapped_.empty()) {
            mapped_.clear();
            v4l2_requestbuffers none{};
            none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
            none.memory = V4L2_MEMORY_MMAP;
            (void)device_.control(VIDIOC_REQBUFS, &none, "VIDIOC_REQBUFS");
        }
    }

    Device device_;
    v4lconvert_data* converter_;
    std::uint32_t forcedSource_;
    CapturePlan plan_;
    v4l2_format wire_{};
    std::optional<v4l2::YCbCrDecoder> decoder_;  // for Y'CbCr wire formats
    std::vector<Mapping> mapped_;
    bool streaming_ = false;
    std::uint64_t sequenceBase_ = 0;
    std::optional<std::uint32_t> lastRawSequence_;
    std::deque<timespec> triggers_;
    std::uint64_t triggered_ = 0;
};

struct Target {
    std::string path;
    std::uint32_t source = 0;
};

Result<Target> parseTarget(std::string_view target) {
    Target parsed;
    const auto question = target.find('?');
    parsed.path = std::string(target.substr(0, question));
    if (parsed.path.empty()) {
        return fail(ErrorCode::InvalidArgument,
                    "v4l2: the URI needs a device node, e.g. v4l2:/dev/video0");
    }
    if (question == std::string_view::npos) {
        return parsed;
    }
    const std::string_view query = target.substr(question + 1);
    if (!query.starts_with("source=") || query.find('&') != std::string_view::npos) {
        return fail(ErrorCode::InvalidArgument,
                    "v4l2:{}: option '{}' is unknown (valid: source=FOURCC)", parsed.path, query);
    }
    auto fourcc = v4l2::parseFourcc(query.substr(7));
    if (!fourcc) {
        return tl::unexpected(fourcc.error());
    }
    parsed.source = *fourcc;
    return parsed;
}

Result<std::unique_ptr<V4l2Camera>> openCameraAt(const Target& target) {
    auto device = Device::open(target.path);
    if (!device) {
        return tl::unexpected(device.error());
    }
    const auto offered = device->formats();
    if (target.source != 0 && !contains(offered, target.source)) {
        std::string names;
        for (const auto fourcc : offered) {
            names += (names.empty() ? "" : ", ") + v4l2::fourccName(fourcc);
        }
        return fail(ErrorCode::InvalidArgument, "v4l2:{}: the device offers no {} (it has: {})",
                    target.path, v4l2::fourccName(target.source), names);
    }
    v4l2_format current{};
    current.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (auto ok = device->control(VIDIOC_G_FMT, &current, "VIDIOC_G_FMT"); !ok) {
        return tl::unexpected(ok.error());
    }
    CameraInfo info;
    info.uri = "v4l2:" + target.path;
    if (target.source != 0) {
        info.uri += "?source=" + v4l2::fourccName(target.source);
    }
    const auto& capability = device->capability();
    info.model = reinterpret_cast<const char*>(capability.card);
    info.serial = reinterpret_cast<const char*>(capability.bus_info);
    const FrameSize largest =
        device->largestSize(target.source != 0 ? target.source : current.fmt.pix.pixelformat);
    info.maxWidth = largest.width;
    info.maxHeight = largest.height;
    info.nativeFormat = PixelFormat::RGB8;  // a colour wire format unless it is a grey one
    for (const auto& direct : kDirectFormats) {
        if (direct.fourcc == current.fmt.pix.pixelformat) {
            info.nativeFormat = direct.format;
        }
    }
    v4lconvert_data* converter = v4lconvert_create(device->fd());
    if (converter == nullptr) {
        return fail(ErrorCode::Internal, "v4l2:{}: libv4lconvert could not be set up", target.path);
    }
    for (const PixelFormat format : {PixelFormat::Mono8, PixelFormat::Mono16, PixelFormat::RGB8}) {
        if (v4l2SourceFor(*device, converter, target.source, largest, format)) {
            info.formats.push_back(format);
        }
    }
    return std::make_unique<V4l2Camera>(std::move(info), std::move(*device), converter,
                                        target.source);
}

class V4l2Driver final : public Driver {
  public:
    std::string_view name() const override { return "v4l2"; }

    std::vector<CameraInfo> enumerate() const override {
        namespace fs = std::filesystem;
        std::vector<std::pair<int, std::string>> nodes;
        std::error_code error;
        for (const auto& entry : fs::directory_iterator("/dev", error)) {
            const std::string name = entry.path().filename().string();
            if (name.starts_with("video") && name.size() > 5 &&
                name.find_first_not_of("0123456789", 5) == std::string::npos) {
                nodes.emplace_back(std::stoi(name.substr(5)), entry.path().string());
            }
        }
        std::sort(nodes.begin(), nodes.end());
        std::vector<CameraInfo> out;
        for (const auto& [number, path] : nodes) {
            // Nodes that are not capture devices (UVC metadata nodes, outputs) are skipped.
            if (auto camera = openCameraAt({path, 0})) {
                out.push_back((*camera)->info());
            }
        }
        return out;
    }

    Result<std::unique_ptr<Camera>> open(std::string_view target) const override {
        auto parsed = parseTarget(target);
        if (!parsed) {
            return tl::unexpected(parsed.error());
        }
        auto camera = openCameraAt(*parsed);
        if (!camera) {
            return tl::unexpected(camera.error());
        }
        return std::unique_ptr<Camera>(std::move(*camera));
    }
};

}  // namespace

std::unique_ptr<Driver> makeV4l2Driver() {
    return std::make_unique<V4l2Driver>();
}

}  // namespace microvol::drivers
