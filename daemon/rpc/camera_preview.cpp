// PreviewCamera: live, downscaled JPEG frames of a session's camera for focus and framing, not
// stored. Each stream runs on a thread of its own (it waits on the camera and on the client,
// which must not hold a pool's thread), at most kMaxPreviews at once; it ends when the client
// goes, the daemon stops, or the camera fails.

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/status.h"
#include "pipeline/io/image.h"

namespace microvol::daemon {

namespace {

constexpr int kMaxPreviews = 4;
constexpr std::chrono::milliseconds kPreviewGrabTimeout{1000};
std::atomic<int> previewsRunning{0};

struct PreviewOptions {
    int maxSide = 640;
    double frameRate = 5;
    int quality = 80;
};

Result<PreviewOptions> previewOptionsFrom(const v1::PreviewCameraRequest& r) {
    PreviewOptions o;
    if (r.max_side() != 0 && (r.max_side() < 16 || r.max_side() > 4096)) {
        return fail(ErrorCode::InvalidArgument,
                    "preview: max_side must be within 16..4096 px, got {}", r.max_side());
    }
    if (!(r.frame_rate() >= 0 && r.frame_rate() <= 30)) {
        return fail(ErrorCode::InvalidArgument,
                    "preview: frame_rate must be within 0..30 /s, got {}", r.frame_rate());
    }
    if (r.quality() < 0 || r.quality() > 100) {
        return fail(ErrorCode::InvalidArgument, "preview: quality must be within 1..100, got {}",
                    r.quality());
    }
    o.maxSide = r.max_side() == 0 ? o.maxSide : r.max_side();
    o.frameRate = r.frame_rate() == 0 ? o.frameRate : r.frame_rate();
    o.quality = r.quality() == 0 ? o.quality : r.quality();
    return o;
}

// The frame as a JPEG whose longer side is at most `maxSide` (8-bit, as a screen shows it).
Status encode(const SessionCameras::Grabbed& grabbed, const PreviewOptions& o,
              v1::PreviewFrame& out) {
    const cv::Mat image = pipeline::viewOf(grabbed.frame);
    const double scale =
        std::min(1.0, static_cast<double>(o.maxSide) / std::max(image.cols, image.rows));
    cv::Mat small;
    cv::resize(image, small, cv::Size(), scale, scale, cv::INTER_AREA);
    if (small.depth() == CV_16U) {
        small.convertTo(small, CV_8U, 1.0 / 257.0);
    }
    if (small.channels() == 3) {
        cv::cvtColor(small, small, cv::COLOR_RGB2BGR);  // OpenCV's encoders take BGR
    }
    std::vector<unsigned char> jpeg;
    if (!cv::imencode(".jpg", small, jpeg, {cv::IMWRITE_JPEG_QUALITY, o.quality})) {
        return fail(ErrorCode::Internal, "preview: the frame could not be encoded");
    }
    out.set_jpeg(jpeg.data(), jpeg.size());
    out.set_width(small.cols);
    out.set_height(small.rows);
    out.set_camera_width(image.cols);
    out.set_camera_height(image.rows);
    out.set_sequence(grabbed.frame.sequence);
    out.set_time_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                        grabbed.frame.timestamp.time_since_epoch())
                        .count());
    out.set_exposure_us(grabbed.config.exposureUs);
    out.set_gain_db(grabbed.config.gainDb);
    return {};
}

class PreviewWriter final : public grpc::ServerWriteReactor<v1::PreviewFrame> {
  public:
    // Refused before it starts: finishes with `status` at once.
    explicit PreviewWriter(const grpc::Status& status) { Finish(status); }

    PreviewWriter(SliceStore& store, SessionCapture& capture, std::int64_t session,
                  PreviewOptions options)
        : store_(&store), capture_(&capture), session_(session), options_(options) {
        thread_ = std::thread([this] { run(); });
    }

    void OnWriteDone(bool ok) override {
        std::lock_guard lock(mutex_);
        writing_ = false;
        gone_ = gone_ || !ok;
        changed_.notify_all();
    }
    void OnCancel() override {
        std::lock_guard lock(mutex_);
        gone_ = true;
        changed_.notify_all();
    }
    void OnDone() override {
        if (thread_.joinable()) {
            thread_.join();  // run() called Finish: it has returned or is returning
            --previewsRunning;
        }
        delete this;
    }

  private:
    void run() {
        const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(1.0 / options_.frameRate));
        auto next = std::chrono::steady_clock::now();
        grpc::Status status = grpc::Status::OK;
        for (;;) {
            {
                std::unique_lock lock(mutex_);
                // Paced, and woken at once when the client goes.
                if (changed_.wait_until(lock, next, [this] { return gone_; })) {
                    status = grpc::Status::CANCELLED;
                    break;
                }
            }
            next = std::chrono::steady_clock::now() + period;
            // The session as it is now: settings changed meanwhile apply to the next frame.
            auto session = store_->session(session_);
            if (!session) {
                status = toGrpcStatus(session.error());
                break;
            }
            auto grabbed = capture_->preview(*session, kPreviewGrabTimeout);
            if (!grabbed) {
                if (grabbed.error().code() == ErrorCode::Timeout ||
                    grabbed.error().code() == ErrorCode::DataLoss) {
                    continue;  // nothing this time (a slow or noisy camera): try again
                }
                status = toGrpcStatus(grabbed.error().withContext("preview"));
                break;
            }
            if (auto ok = encode(*grabbed, options_, frame_); !ok) {
                status = toGrpcStatus(ok.error());
                break;
            }
            std::unique_lock lock(mutex_);
            writing_ = true;
            StartWrite(&frame_);
            changed_.wait(lock, [this] { return !writing_ || gone_; });
            if (gone_) {
                // A write in flight completes (or fails) before Finish may be called.
                changed_.wait(lock, [this] { return !writing_; });
                status = grpc::Status::CANCELLED;
                break;
            }
        }
        Finish(status);
    }

    SliceStore* store_ = nullptr;
    SessionCapture* capture_ = nullptr;
    std::int64_t session_ = 0;
    PreviewOptions options_;
    v1::PreviewFrame frame_;
    std::mutex mutex_;
    std::condition_variable changed_;
    bool writing_ = false;
    bool gone_ = false;
    std::thread thread_;
};

}  // namespace

grpc::ServerWriteReactor<v1::PreviewFrame>* MicrovolService::PreviewCamera(
    grpc::CallbackServerContext*, const v1::PreviewCameraRequest* request) {
    auto options = previewOptionsFrom(*request);
    if (!options) {
        return new PreviewWriter(toGrpcStatus(options.error()));
    }
    auto session = parts_.store.session(request->session_id());
    if (!session) {
        return new PreviewWriter(toGrpcStatus(session.error()));
    }
    if (session->cameraUri.empty()) {
        return new PreviewWriter(
            toGrpcStatus(Error(ErrorCode::FailedPrecondition,
                               fmt::format("session {}: has no camera URI", session->id))));
    }
    if (++previewsRunning > kMaxPreviews) {
        --previewsRunning;
        return new PreviewWriter(
            grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                         fmt::format("preview: {} camera previews run already (the most at once)",
                                     kMaxPreviews)));
    }
    return new PreviewWriter(parts_.store, parts_.capture, session->id, *options);
}

}  // namespace microvol::daemon
