#include "drivers/aravis/gige_replay_server.h"

#include <arv.h>

#include <atomic>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"

namespace microvol::drivers {

namespace {

constexpr std::chrono::milliseconds kSourceTimeout{1000};

// The source frame as an image of `target`'s layout.
cv::Mat convertTo(const Frame& frame, ArvPixelFormat target) {
    const cv::Mat image = pipeline::viewOf(frame);
    cv::Mat gray = image.channels() == 3 ? pipeline::grayOf(image) : image;
    cv::Mat out;
    switch (target) {
        case ARV_PIXEL_FORMAT_MONO_8:
            if (gray.depth() == CV_16U) {
                gray.convertTo(out, CV_8U, 1.0 / double(1 << (frame.significantBits() - 8)));
            } else {
                out = gray;
            }
            return out;
        case ARV_PIXEL_FORMAT_MONO_16:
            if (gray.depth() == CV_8U) {
                gray.convertTo(out, CV_16U, 256.0);
            } else {
                out = gray;
            }
            return out;
        case ARV_PIXEL_FORMAT_RGB_8_PACKED:
            if (image.channels() == 3) {
                return image;
            }
            if (gray.depth() == CV_16U) {
                cv::Mat gray8;
                gray.convertTo(gray8, CV_8U, 1.0 / double(1 << (frame.significantBits() - 8)));
                gray = gray8;
            }
            cv::cvtColor(gray, out, cv::COLOR_GRAY2RGB);
            return out;
        default:
            return {};
    }
}

}  // namespace

struct GigeReplayServer::State {
    std::unique_ptr<Camera> source;
    ArvGvFakeCamera* camera = nullptr;
    ArvFakeCamera* fake = nullptr;  // camera's register model, owned by it
    std::atomic<std::uint64_t> served{0};
    std::atomic<std::uint64_t> failures{0};

    // Aravis' camera thread, once per frame the client acquires.
    static void fill(ArvBuffer* buffer, void* data, guint32 /*exposureUs*/, guint32 /*gain*/,
                     ArvPixelFormat format) {
        auto* state = static_cast<State*>(data);
        // The fill pattern is the one writer of the buffer's image: Aravis hands it over for
        // exactly this, behind a const API. The buffer's own sizes are set only after the fill;
        // the fake camera allocated it with its payload size, image at offset 0.
        auto* pixels =
            static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
        const std::size_t size = arv_fake_camera_get_payload(state->fake);
        const int width = arv_buffer_get_image_width(buffer);
        const int height = arv_buffer_get_image_height(buffer);
        const std::size_t rowBytes =
            static_cast<std::size_t>(width) * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8;
        if (pixels == nullptr || rowBytes * static_cast<std::size_t>(height) > size) {
            ++state->failures;
            return;
        }
        std::memset(pixels, 0, rowBytes * static_cast<std::size_t>(height));
        auto frame = state->source->grab(kSourceTimeout);
        if (!frame) {
            ++state->failures;
            return;
        }
        const cv::Mat image = convertTo(*frame, format);
        if (image.empty()) {
            ++state->failures;
            return;
        }
        const int rows = std::min(height, image.rows);
        const std::size_t copied = std::min(
            rowBytes, static_cast<std::size_t>(std::min(width, image.cols)) * image.elemSize());
        for (int y = 0; y < rows; ++y) {
            std::memcpy(pixels + rowBytes * y, image.ptr(y), copied);
        }
        ++state->served;
    }
};

Result<std::unique_ptr<GigeReplayServer>> GigeReplayServer::start(
    std::unique_ptr<Camera> source, const std::string& interfaceAddress,
    const std::string& serial) {
    if (!source || source->state() != CameraState::Running) {
        return fail(ErrorCode::InvalidArgument,
                    "gige replay: the source camera must be configured and started");
    }
    auto state = std::make_unique<State>();
    state->source = std::move(source);
    state->camera = arv_gv_fake_camera_new(interfaceAddress.c_str(), serial.c_str());
    if (state->camera == nullptr || !arv_gv_fake_camera_is_running(state->camera)) {
        if (state->camera != nullptr) {
            g_object_unref(state->camera);
        }
        return fail(ErrorCode::Unavailable,
                    "gige replay: cannot serve a GigE Vision camera on {} (is another one "
                    "listening there?)",
                    interfaceAddress);
    }
    state->fake = arv_gv_fake_camera_get_fake_camera(state->camera);
    arv_fake_camera_set_fill_pattern(state->fake, &State::fill, state.get());
    return std::unique_ptr<GigeReplayServer>(new GigeReplayServer(std::move(state)));
}

GigeReplayServer::GigeReplayServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

GigeReplayServer::~GigeReplayServer() {
    // Stops Aravis' threads (and with them the fill callbacks) before the source goes.
    g_object_unref(state_->camera);
}

std::uint64_t GigeReplayServer::framesServed() const {
    return state_->served;
}

std::uint64_t GigeReplayServer::sourceFailures() const {
    return state_->failures;
}

}  // namespace microvol::drivers
