#include "drivers/aravis/aravis_driver.h"

#include <arv.h>

#include <atomic>
#include <cstring>
#include <mutex>

namespace microvol::drivers {

namespace {

// Frames queued for the stream: enough that a reader busy for a few frame periods loses none.
constexpr int kBuffers = 16;
// Stream tuning (tuneStream).
constexpr double kPacketRequestRatio = 0.5;
constexpr guint kPacketTimeoutUs = 40000;
constexpr guint kFrameRetentionUs = 500000;

struct PixelFormatEntry {
    ArvPixelFormat arv;
    PixelFormat format;
    int significantBits;
};

constexpr PixelFormatEntry kFormats[] = {
    {ARV_PIXEL_FORMAT_MONO_8, PixelFormat::Mono8, 8},
    {ARV_PIXEL_FORMAT_MONO_16, PixelFormat::Mono16, 16},
    {ARV_PIXEL_FORMAT_MONO_12, PixelFormat::Mono16, 12},
    {ARV_PIXEL_FORMAT_MONO_14, PixelFormat::Mono16, 14},
    {ARV_PIXEL_FORMAT_RGB_8_PACKED, PixelFormat::RGB8, 8},
};

std::string takeMessage(GError* error) {
    std::string message = error != nullptr ? error->message : "unknown Aravis error";
    if (error != nullptr) {
        g_error_free(error);
    }
    return message;
}

class AravisCamera final : public Camera {
  public:
    AravisCamera(CameraInfo info, ArvCamera* camera, std::vector<ArvPixelFormat> available)
        : Camera(std::move(info)), camera_(camera), available_(std::move(available)) {
        // control-lost may arrive on any Aravis thread: it only raises a flag.
        lostHandler_ = g_signal_connect(arv_camera_get_device(camera_), "control-lost",
                                        G_CALLBACK(+[](ArvDevice*, gpointer self) {
                                            static_cast<AravisCamera*>(self)->controlLost_ = true;
                                        }),
                                        this);
    }

    ~AravisCamera() override {
        releaseStream();
        g_signal_handler_disconnect(arv_camera_get_device(camera_), lostHandler_);
        g_object_unref(camera_);
    }

  protected:
    ConfigStatus validateDevice(CameraConfig& config) const override {
        ConfigStatus status = ConfigStatus::Valid;
        if (!arvFormatFor(config.format)) {
            config.format = PixelFormat::Mono8;
            status = ConfigStatus::Adjusted;
            if (!arvFormatFor(config.format)) {
                return ConfigStatus::Invalid;
            }
        }
        gint minW = 1, maxW = info().maxWidth, minH = 1, maxH = info().maxHeight;
        arv_camera_get_width_bounds(camera_, &minW, &maxW, nullptr);
        arv_camera_get_height_bounds(camera_, &minH, &maxH, nullptr);
        const gint incW = std::max(1, arv_camera_get_width_increment(camera_, nullptr));
        const gint incH = std::max(1, arv_camera_get_height_increment(camera_, nullptr));
        const auto fit = [&](int requested, gint lo, gint hi, gint increment) {
            const int value = requested == 0 ? hi : std::clamp(requested, lo, hi);
            return value - (value - lo) % increment;
        };
        const int width = fit(config.width, minW, maxW, incW);
        const int height = fit(config.height, minH, maxH, incH);
        if ((config.width != 0 && width != config.width) ||
            (config.height != 0 && height != config.height)) {
            status = ConfigStatus::Adjusted;
        }
        config.width = width;
        config.height = height;
        return status;
    }

    Status configureDevice(const CameraConfig& config) override {
        GError* error = nullptr;
        const auto check = [&](const char* what) -> Status {
            if (error != nullptr) {
                return fail(ErrorCode::InvalidArgument, "{}: {}: {}", info().uri, what,
                            takeMessage(error));
            }
            return {};
        };
        arv_camera_set_pixel_format(camera_, *arvFormatFor(config.format), &error);
        if (auto ok = check("PixelFormat"); !ok) {
            return ok;
        }
        arv_camera_set_region(camera_, 0, 0, config.width, config.height, &error);
        if (auto ok = check("region"); !ok) {
            return ok;
        }
        if (config.frameRate > 0) {
            arv_camera_set_frame_rate(camera_, config.frameRate, &error);
            if (auto ok = check("AcquisitionFrameRate"); !ok) {
                return ok;
            }
        }
        if (config.exposureUs > 0) {
            arv_camera_set_exposure_time(camera_, config.exposureUs, &error);
            if (auto ok = check("ExposureTime"); !ok) {
                return ok;
            }
        }
        if (config.gainDb != 0 && arv_camera_is_gain_available(camera_, nullptr)) {
            arv_camera_set_gain(camera_, config.gainDb, &error);
            if (auto ok = check("Gain"); !ok) {
                return ok;
            }
        }
        if (config.softwareTrigger) {
            arv_camera_set_trigger(camera_, "Software", &error);
        } else {
            arv_camera_clear_triggers(camera_, &error);
        }
        if (auto ok = check("trigger"); !ok) {
            return ok;
        }
        format_ = config.format;
        significantBits_ = significantBitsFor(config.format);
        return {};
    }

    Status startDevice() override {
        if (controlLost_) {
            return fail(ErrorCode::Unavailable, "{}: control of the camera was lost; reopen it",
                        info().uri);
        }
        GError* error = nullptr;
        ArvStream* stream = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
        {
            std::lock_guard lock(streamMutex_);
            stream_ = stream;
        }
        if (stream_ == nullptr) {
            return fail(ErrorCode::Unavailable, "{}: cannot create a stream: {}", info().uri,
                        takeMessage(error));
        }
        tuneStream();
        const guint payload = arv_camera_get_payload(camera_, nullptr);
        for (int i = 0; i < kBuffers; ++i) {
            arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
        }
        arv_camera_start_acquisition(camera_, &error);
        if (error != nullptr) {
            releaseStream();
            return fail(ErrorCode::Unavailable, "{}: cannot start acquisition: {}", info().uri,
                        takeMessage(error));
        }
        lastFrameId_.reset();
        sequence_ = 0;
        return {};
    }

    void stopDevice() override { releaseStream(); }

    Status triggerDevice() override {
        GError* error = nullptr;
        arv_camera_software_trigger(camera_, &error);
        if (error != nullptr) {
            return fail(controlLost_ ? ErrorCode::Unavailable : ErrorCode::Io,
                        "{}: trigger failed: {}", info().uri, takeMessage(error));
        }
        return {};
    }

    Result<Frame> grabDevice(std::chrono::milliseconds timeout) override {
        if (controlLost_) {
            return fail(ErrorCode::Unavailable, "{}: camera disconnected (control lost)",
                        info().uri);
        }
        ArvBuffer* buffer =
            arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(timeout.count()) * 1000);
        if (buffer == nullptr) {
            if (controlLost_) {
                return fail(ErrorCode::Unavailable, "{}: camera disconnected (control lost)",
                            info().uri);
            }
            return fail(ErrorCode::Timeout, "{}: no frame within {} ms", info().uri,
                        timeout.count());
        }
        // Give the buffer back to the stream whatever happens below.
        struct Requeue {
            ArvStream* stream;
            ArvBuffer* buffer;
            ~Requeue() { arv_stream_push_buffer(stream, buffer); }
        } requeue{stream_, buffer};
        const std::uint64_t sequence = advanceSequence(arv_buffer_get_frame_id(buffer));
        const ArvBufferStatus status = arv_buffer_get_status(buffer);
        if (status != ARV_BUFFER_STATUS_SUCCESS) {
            return fail(ErrorCode::DataLoss, "{}: frame {} incomplete (Aravis buffer status {})",
                        info().uri, sequence, static_cast<int>(status));
        }
        const int width = arv_buffer_get_image_width(buffer);
        const int height = arv_buffer_get_image_height(buffer);
        auto frame = Frame::create(format_, width, height, significantBits_);
        if (!frame) {
            return frame;
        }
        std::size_t size = 0;
        const void* data = arv_buffer_get_image_data(buffer, &size);
        if (data == nullptr || size < frame->bytes().size()) {
            return fail(ErrorCode::DataLoss, "{}: frame {} holds {} bytes, {}x{} {} needs {}",
                        info().uri, sequence, size, width, height, pixelFormatName(format_),
                        frame->bytes().size());
        }
        std::memcpy(frame->bytes().data(), data, frame->bytes().size());
        frame->sequence = sequence;
        frame->timestamp = std::chrono::system_clock::now();
        return frame;
    }

    void addDeviceCounters(CaptureCounters& counters) const override {
        std::lock_guard lock(streamMutex_);
        counters.packetsResent = resent_;
        counters.packetsMissing = missing_;
        if (stream_ != nullptr && ARV_IS_GV_STREAM(stream_)) {
            guint64 resent = 0;
            guint64 missing = 0;
            arv_gv_stream_get_statistics(ARV_GV_STREAM(stream_), &resent, &missing);
            counters.packetsResent += resent;
            counters.packetsMissing += missing;
        }
    }

  private:
    // A GigE Vision stream that recovers lost packets on a loaded machine and a lossy link: every
    // missing packet is asked for again (up to half a frame's), a frame is held for 0.5 s waiting
    // for them (Aravis: 0.1 s, too short when both cores are busy rendering), and the socket
    // buffer holds a whole frame, so a late reader loses nothing to the kernel.
    void tuneStream() {
        if (!ARV_IS_GV_STREAM(stream_)) {
            return;  // USB3 Vision: no packets to resend
        }
        g_object_set(stream_, "packet-resend", ARV_GV_STREAM_PACKET_RESEND_ALWAYS,
                     "packet-request-ratio", kPacketRequestRatio, "packet-timeout",
                     kPacketTimeoutUs, "frame-retention", kFrameRetentionUs, "socket-buffer",
                     ARV_GV_STREAM_SOCKET_BUFFER_AUTO, nullptr);
    }

    std::optional<ArvPixelFormat> arvFormatFor(PixelFormat format) const {
        for (const auto& entry : kFormats) {
            if (entry.format == format &&
                std::find(available_.begin(), available_.end(), entry.arv) != available_.end()) {
                return entry.arv;
            }
        }
        return std::nullopt;
    }

    int significantBitsFor(PixelFormat format) const {
        const auto arv = arvFormatFor(format);
        for (const auto& entry : kFormats) {
            if (arv && entry.arv == *arv) {
                return entry.significantBits;
            }
        }
        return 0;
    }

    // GigE Vision block ids are 16-bit and skip 0: unwrap them into a 64-bit sequence.
    std::uint64_t advanceSequence(guint64 frameId) {
        if (lastFrameId_) {
            guint64 step = frameId >= *lastFrameId_ ? frameId - *lastFrameId_
                                                    : frameId + 65535 - *lastFrameId_;
            if (step == 0 || step > 32768) {
                step = 1;  // a restart or reordering: do not invent a gap
            }
            sequence_ += step;
        }
        lastFrameId_ = frameId;
        return sequence_;
    }

    void releaseStream() {
        if (stream_ != nullptr) {
            arv_camera_stop_acquisition(camera_, nullptr);
            // The stream's packet statistics outlive it: counters() keeps counting from them.
            std::lock_guard lock(streamMutex_);
            if (ARV_IS_GV_STREAM(stream_)) {
                guint64 resent = 0;
                guint64 missing = 0;
                arv_gv_stream_get_statistics(ARV_GV_STREAM(stream_), &resent, &missing);
                resent_ += resent;
                missing_ += missing;
            }
            g_object_unref(stream_);
            stream_ = nullptr;
        }
    }

    ArvCamera* camera_;
    std::vector<ArvPixelFormat> available_;
    gulong lostHandler_ = 0;
    std::atomic<bool> controlLost_{false};
    mutable std::mutex streamMutex_;  // guards stream_'s replacement against counters()
    ArvStream* stream_ = nullptr;
    std::uint64_t resent_ = 0;  // packet statistics of the streams released so far
    std::uint64_t missing_ = 0;
    PixelFormat format_ = PixelFormat::Mono8;
    int significantBits_ = 0;
    std::optional<guint64> lastFrameId_;
    std::uint64_t sequence_ = 0;
};

class AravisDriver final : public Driver {
  public:
    std::string_view name() const override { return "aravis"; }

    std::vector<CameraInfo> enumerate() const override {
        arv_update_device_list();
        std::vector<CameraInfo> out;
        for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
            CameraInfo info;
            info.uri = std::string("aravis:") + arv_get_device_id(i);
            info.model = arv_get_device_model(i) != nullptr ? arv_get_device_model(i) : "";
            info.serial =
                arv_get_device_serial_nbr(i) != nullptr ? arv_get_device_serial_nbr(i) : "";
            out.push_back(std::move(info));
        }
        return out;
    }

    Result<std::unique_ptr<Camera>> open(std::string_view target) const override {
        GError* error = nullptr;
        const std::string name(target);
        ArvCamera* camera = arv_camera_new(name.c_str(), &error);
        if (camera == nullptr) {
            return fail(ErrorCode::NotFound, "aravis:{}: no such camera: {}", name,
                        takeMessage(error));
        }
        CameraInfo info;
        info.uri = "aravis:" + name;
        const char* model = arv_camera_get_model_name(camera, nullptr);
        const char* serial = arv_camera_get_device_id(camera, nullptr);
        info.model = model != nullptr ? model : "";
        info.serial = serial != nullptr ? serial : "";
        gint width = 0;
        gint height = 0;
        arv_camera_get_sensor_size(camera, &width, &height, nullptr);
        info.maxWidth = width;
        info.maxHeight = height;
        guint count = 0;
        gint64* formats = arv_camera_dup_available_pixel_formats(camera, &count, nullptr);
        std::vector<ArvPixelFormat> available;
        for (guint i = 0; i < count; ++i) {
            available.push_back(static_cast<ArvPixelFormat>(formats[i]));
            for (const auto& entry : kFormats) {
                if (entry.arv == static_cast<ArvPixelFormat>(formats[i]) &&
                    std::find(info.formats.begin(), info.formats.end(), entry.format) ==
                        info.formats.end()) {
                    info.formats.push_back(entry.format);
                }
            }
        }
        g_free(formats);
        const ArvPixelFormat current = arv_camera_get_pixel_format(camera, nullptr);
        for (const auto& entry : kFormats) {
            if (entry.arv == current) {
                info.nativeFormat = entry.format;
            }
        }
        return std::unique_ptr<Camera>(
            new AravisCamera(std::move(info), camera, std::move(available)));
    }
};

}  // namespace

std::unique_ptr<Driver> makeAravisDriver() {
    return std::make_unique<AravisDriver>();
}

}  // namespace microvol::drivers
