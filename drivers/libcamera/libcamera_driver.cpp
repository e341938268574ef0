#include "drivers/libcamera/libcamera_driver.h"

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <mutex>

#include <libcamera/libcamera.h>

namespace microvol::drivers {

namespace {

namespace lc = libcamera;

struct FormatEntry {
    lc::PixelFormat libcamera;
    PixelFormat format;
    int significantBits;
};

// In order of preference for each PixelFormat.
const FormatEntry kFormats[] = {
    {lc::formats::R8, PixelFormat::Mono8, 8},
    {lc::formats::R12, PixelFormat::Mono16, 12},
    {lc::formats::R10, PixelFormat::Mono16, 10},
    {lc::formats::BGR888, PixelFormat::RGB8, 8},
};

const FormatEntry* entryFor(const lc::PixelFormat& format) {
    for (const auto& entry : kFormats) {
        if (entry.libcamera == format) {
            return &entry;
        }
    }
    return nullptr;
}

// libcamera allows one CameraManager per process, started once and kept for the process's
// lifetime: libcamera 0.0.3 crashes in a second manager started after the first was destroyed
// (found by the vimc kernel test: enumerate, then open). Never destroyed: at exit libcamera's
// own static state may already be gone.
std::shared_ptr<lc::CameraManager> sharedManager() {
    static std::mutex mutex;
    static std::shared_ptr<lc::CameraManager>* started = nullptr;
    std::lock_guard lock(mutex);
    if (started != nullptr) {
        return *started;
    }
    // libcamera logs every start at INFO on stderr: errors only, unless the user set
    // LIBCAMERA_LOG_LEVELS (read when its logger first starts, hence the environment).
    ::setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", /*overwrite=*/0);
    auto manager = std::make_shared<lc::CameraManager>();
    if (manager->start() != 0) {
        return nullptr;
    }
    started = new std::shared_ptr<lc::CameraManager>(std::move(manager));  // NOLINT: kept
    return *started;
}

class LibcameraCamera final : public Camera {
  public:
    LibcameraCamera(CameraInfo info, std::shared_ptr<lc::CameraManager> manager,
                    std::shared_ptr<lc::Camera> camera)
        : Camera(std::move(info)), manager_(std::move(manager)), camera_(std::move(camera)) {
        camera_->requestCompleted.connect(this, &LibcameraCamera::onRequestCompleted);
        camera_->disconnected.connect(this, &LibcameraCamera::onDisconnected);
    }

    ~LibcameraCamera() override {
        releaseStream();
        camera_->requestCompleted.disconnect(this);
        camera_->disconnected.disconnect(this);
        camera_->release();
    }

  protected:
    ConfigStatus validateDevice(CameraConfig& config) const override {
        auto generated = generate(config);
        if (!generated) {
            return ConfigStatus::Invalid;
        }
        const lc::CameraConfiguration::Status status = generated->validate();
        if (status == lc::CameraConfiguration::Invalid) {
            return ConfigStatus::Invalid;
        }
        const lc::StreamConfiguration& stream = generated->at(0);
        const FormatEntry* entry = entryFor(stream.pixelFormat);
        if (entry == nullptr) {
            return ConfigStatus::Invalid;  // adjusted to something microvol cannot hold
        }
        ConfigStatus result = status == lc::CameraConfiguration::Adjusted ? ConfigStatus::Adjusted
                                                                          : ConfigStatus::Valid;
        if (config.format != entry->format) {
            result = ConfigStatus::Adjusted;
        }
        config.format = entry->format;
        config.width = static_cast<int>(stream.size.width);
        config.height = static_cast<int>(stream.size.height);
        return result;
    }

    Status configureDevice(const CameraConfig& config) override {
        configuration_ = generate(config);
        if (!configuration_ || configuration_->validate() == lc::CameraConfiguration::Invalid ||
            camera_->configure(configuration_.get()) != 0) {
            return fail(ErrorCode::InvalidArgument, "{}: libcamera refused the configuration",
                        info().uri);
        }
        const FormatEntry* entry = entryFor(configuration_->at(0).pixelFormat);
        format_ = entry->format;
        significantBits_ = entry->significantBits;
        return {};
    }

    Status startDevice() override {
        if (disconnected_) {
            return fail(ErrorCode::Unavailable, "{}: the camera was disconnected; reopen it",
                        info().uri);
        }
        lc::Stream* stream = configuration_->at(0).stream();
        allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
        if (allocator_->allocate(stream) < 0) {
            return fail(ErrorCode::ResourceExhausted, "{}: cannot allocate frame buffers",
                        info().uri);
        }
        for (const auto& buffer : allocator_->buffers(stream)) {
            const auto& plane = buffer->planes().front();
            void* start = ::mmap(nullptr, plane.offset + plane.length, PROT_READ, MAP_SHARED,
                                 plane.fd.get(), 0);
            if (start == MAP_FAILED) {
                releaseStream();
                return fail(ErrorCode::Io, "{}: cannot map a frame buffer", info().uri);
            }
            mappings_.push_back({buffer.get(), static_cast<std::uint8_t*>(start),
                                 plane.offset + std::size_t{plane.length}, plane.offset});
            auto request = camera_->createRequest();
            if (!request || request->addBuffer(stream, buffer.get()) != 0) {
                releaseStream();
                return fail(ErrorCode::Internal, "{}: cannot create a request", info().uri);
            }
            requests_.push_back(std::move(request));
        }
        lc::ControlList controls;
        if (config().frameRate > 0) {
            const auto frameUs = static_cast<std::int64_t>(std::lround(1e6 / config().frameRate));
            const std::int64_t limits[2] = {frameUs, frameUs};
            controls.set(lc::controls::FrameDurationLimits,
                         lc::Span<const std::int64_t, 2>(limits));
        }
        if (camera_->start(&controls) != 0) {
            releaseStream();
            return fail(ErrorCode::Unavailable, "{}: cannot start streaming", info().uri);
        }
        started_ = true;
        triggers_ = 0;
        {
            std::lock_guard lock(mutex_);
            pendingTriggers_ = 0;
        }
        // Every request queued in both modes: a device may stream only with several buffers
        // queued (vimc needs two), so a software trigger cannot be one request per trigger.
        for (auto& request : requests_) {
            queue(*request);
        }
        return {};
    }

    void stopDevice() override { releaseStream(); }

    // A software trigger delivers the first frame completed after it: the frames completed
    // before are given back to the camera unread.
    Status triggerDevice() override {
        std::deque<lc::Request*> before;
        {
            std::lock_guard lock(mutex_);
            before.swap(done_);
            ++pendingTriggers_;
        }
        for (lc::Request* request : before) {
            request->reuse(lc::Request::ReuseBuffers);
            queue(*request);
        }
        return {};
    }

    Result<Frame> grabDevice(std::chrono::milliseconds timeout) override {
        std::unique_lock lock(mutex_);
        const bool triggered = config().softwareTrigger;
        completedOrLost_.wait_for(lock, timeout, [&] {
            return disconnected_ || (!done_.empty() && (!triggered || pendingTriggers_ > 0));
        });
        if (disconnected_) {
            return fail(ErrorCode::Unavailable, "{}: camera disconnected", info().uri);
        }
        if (done_.empty() || (triggered && pendingTriggers_ == 0)) {
            return fail(ErrorCode::Timeout, "{}: no frame within {} ms{}", info().uri,
                        timeout.count(), triggered ? " (waiting for a trigger)" : "");
        }
        lc::Request* request = done_.front();
        done_.pop_front();
        if (triggered) {
            --pendingTriggers_;
        }
        lock.unlock();
        auto frame = copyOut(*request);
        request->reuse(lc::Request::ReuseBuffers);
        queue(*request);
        return frame;
    }

  private:
    struct Mapping {
        const lc::FrameBuffer* buffer;
        std::uint8_t* base;
        std::size_t length;
        std::size_t offset;
    };

    std::unique_ptr<lc::CameraConfiguration> generate(const CameraConfig& config) const {
        auto generated = camera_->generateConfiguration({lc::StreamRole::StillCapture});
        if (!generated || generated->size() != 1) {
            return nullptr;
        }
        lc::StreamConfiguration& stream = generated->at(0);
        for (const auto& entry : kFormats) {
            if (entry.format == config.format) {
                stream.pixelFormat = entry.libcamera;
                break;
            }
        }
        if (config.width > 0 && config.height > 0) {
            stream.size =
                lc::Size(static_cast<unsigned>(config.width), static_cast<unsigned>(config.height));
        }
        return generated;
    }

    void queue(lc::Request& request) {
        if (config().exposureUs > 0) {
            request.controls().set(lc::controls::ExposureTime,
                                   static_cast<std::int32_t>(std::lround(config().exposureUs)));
        }
        if (config().gainDb != 0) {
            request.controls().set(lc::controls::AnalogueGain,
                                   static_cast<float>(std::pow(10.0, config().gainDb / 20.0)));
        }
        camera_->queueRequest(&request);
    }

    // libcamera's thread: only hand the request over.
    void onRequestCompleted(lc::Request* request) {
        if (request->status() == lc::Request::RequestCancelled) {
            return;  // stop() in progress
        }
        {
            std::lock_guard lock(mutex_);
            done_.push_back(request);
        }
        completedOrLost_.notify_one();
    }

    void onDisconnected() {
        {
            std::lock_guard lock(mutex_);
            disconnected_ = true;
        }
        completedOrLost_.notify_one();
    }

    Result<Frame> copyOut(lc::Request& request) {
        const auto& [stream, buffer] = *request.buffers().begin();
        const lc::FrameMetadata& metadata = buffer->metadata();
        const std::uint64_t sequence =
            config().softwareTrigger ? triggers_++ : std::uint64_t{metadata.sequence};
        if (metadata.status != lc::FrameMetadata::FrameSuccess) {
            return fail(ErrorCode::DataLoss, "{}: frame {} failed in the pipeline", info().uri,
                        sequence);
        }
        const lc::StreamConfiguration& configuration = stream->configuration();
        auto frame = Frame::create(format_, static_cast<int>(configuration.size.width),
                                   static_cast<int>(configuration.size.height), significantBits_);
        if (!frame) {
            return frame;
        }
        const auto mapping = std::find_if(mappings_.begin(), mappings_.end(),
                                          [&](const Mapping& m) { return m.buffer == buffer; });
        const std::size_t pitch = configuration.stride;
        if (mapping == mappings_.end() ||
            mapping->offset + pitch * (frame->height() - 1) + frame->stride() > mapping->length) {
            return fail(ErrorCode::DataLoss, "{}: frame {} is smaller than its format says",
                        info().uri, sequence);
        }
        for (int y = 0; y < frame->height(); ++y) {
            std::memcpy(frame->row(y), mapping->base + mapping->offset + pitch * y,
                        frame->stride());
        }
        frame->sequence = sequence;
        // The metadata timestamp is CLOCK_MONOTONIC in ns (libcamera's contract).
        timespec now{};
        ::clock_gettime(CLOCK_MONOTONIC, &now);
        const auto nowNs = static_cast<std::int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
        frame->timestamp =
            std::chrono::system_clock::now() -
            std::chrono::duration_cast<std::chrono::system_clock::duration>(
                std::chrono::nanoseconds(nowNs - static_cast<std::int64_t>(metadata.timestamp)));
        return frame;
    }

    void releaseStream() {
        if (started_) {
            camera_->stop();  // completes every queued request as cancelled, synchronously
            started_ = false;
        }
        {
            std::lock_guard lock(mutex_);
            done_.clear();
        }
        requests_.clear();
        for (const auto& mapping : mappings_) {
            ::munmap(mapping.base, mapping.length);
        }
        mappings_.clear();
        allocator_.reset();
    }

    std::shared_ptr<lc::CameraManager> manager_;
    std::shared_ptr<lc::Camera> camera_;
    std::unique_ptr<lc::CameraConfiguration> configuration_;
    std::unique_ptr<lc::FrameBufferAllocator> allocator_;
    std::vector<std::unique_ptr<lc::Request>> requests_;
    std::vector<Mapping> mappings_;
    PixelFormat format_ = PixelFormat::Mono8;
    int significantBits_ = 8;
    bool started_ = false;
    std::uint64_t triggers_ = 0;

    std::mutex mutex_;  // guards done_, pendingTriggers_, disconnected_ (libcamera's thread writes)
    std::condition_variable completedOrLost_;
    std::deque<lc::Request*> done_;
    std::uint64_t pendingTriggers_ = 0;  // software trigger: triggers not yet answered
    bool disconnected_ = false;
};

CameraInfo describe(lc::Camera& camera) {
    CameraInfo info;
    info.uri = "libcamera:" + camera.id();
    const auto& properties = camera.properties();
    if (const auto model = properties.get(lc::properties::Model)) {
        info.model = *model;
    }
    info.serial = camera.id();
    if (const auto size = properties.get(lc::properties::PixelArraySize)) {
        info.maxWidth = static_cast<int>(size->width);
        info.maxHeight = static_cast<int>(size->height);
    }
    if (auto generated = camera.generateConfiguration({lc::StreamRole::StillCapture})) {
        const auto& stream = generated->at(0);
        for (const auto& entry : kFormats) {
            const auto& offered = stream.formats().pixelformats();
            if (std::find(offered.begin(), offered.end(), entry.libcamera) != offered.end() &&
                std::find(info.formats.begin(), info.formats.end(), entry.format) ==
                    info.formats.end()) {
                info.formats.push_back(entry.format);
            }
        }
        if (const FormatEntry* current = entryFor(stream.pixelFormat)) {
            info.nativeFormat = current->format;
        }
        if (info.maxWidth == 0) {
            info.maxWidth = static_cast<int>(stream.size.width);
            info.maxHeight = static_cast<int>(stream.size.height);
        }
    }
    return info;
}

class LibcameraDriver final : public Driver {
  public:
    std::string_view name() const override { return "libcamera"; }

    std::vector<CameraInfo> enumerate() const override {
        std::vector<CameraInfo> out;
        if (auto manager = sharedManager()) {
            for (const auto& camera : manager->cameras()) {
                out.push_back(describe(*camera));
            }
        }
        return out;
    }

    Result<std::unique_ptr<Camera>> open(std::string_view target) const override {
        auto manager = sharedManager();
        if (!manager) {
            return fail(ErrorCode::Unavailable, "libcamera:{}: the camera manager did not start",
                        target);
        }
        const std::string id(target);
        auto camera = manager->get(id);
        if (!camera) {
            std::string known;
            for (const auto& c : manager->cameras()) {
                known += (known.empty() ? "" : ", ") + c->id();
            }
            return fail(ErrorCode::NotFound, "libcamera:{}: no such camera (libcamera sees: {})",
                        id, known.empty() ? "none" : known);
        }
        if (camera->acquire() != 0) {
            return fail(ErrorCode::Unavailable, "libcamera:{}: the camera is in use", id);
        }
        // Described first: the arguments' order of evaluation is unspecified, and the camera
        // moved into its parameter before describe() read it was a null dereference.
        CameraInfo info = describe(*camera);
        return std::unique_ptr<Camera>(
            new LibcameraCamera(std::move(info), std::move(manager), std::move(camera)));
    }
};

}  // namespace

std::unique_ptr<Driver> makeLibcameraDriver() {
    return std::make_unique<LibcameraDriver>();
}

}  // namespace microvol::drivers
