#include "drivers/replay/replay_driver.h"
#include "drivers/replay/replay_hints.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/file_list.h"
#include "pipeline/io/image.h"
#include "pipeline/io/section_file.h"

namespace microvol::drivers {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

enum class FaultKind { Drop, Stall, Corrupt, Disconnect };

struct Source {
    fs::path file;
    int page = 0;
    double thicknessUm = 0;
    double pixelSizeUm = 0;
};

struct ReplayOptions {
    double fps = 0;
    bool loop = false;
    std::multimap<std::uint64_t, FaultKind> faults;
};

constexpr double kMinFps = 0.01;
constexpr double kMaxFps = 10000;

Result<ReplayOptions> parseQuery(std::string_view query) {
    ReplayOptions o;
    std::stringstream in{std::string(query)};
    std::string item;
    while (std::getline(in, item, '&')) {
        if (item.empty()) {
            continue;
        }
        const auto eq = item.find('=');
        const std::string key = item.substr(0, eq);
        const std::string value = eq == std::string::npos ? "" : item.substr(eq + 1);
        if (key == "fps") {
            try {
                std::size_t used = 0;
                o.fps = std::stod(value, &used);
                if (used != value.size()) {
                    o.fps = -1;
                }
            } catch (const std::exception&) {
                o.fps = -1;
            }
            // 0: unpaced; otherwise a frame period between 0.1 ms and 100 s (a rate like 1e-300
            // would make the period overflow the clock).
            if (!(o.fps == 0 || (o.fps >= kMinFps && o.fps <= kMaxFps))) {
                return fail(ErrorCode::InvalidArgument,
                            "replay: fps must be 0 (unpaced) or within {}..{}, got '{}'", kMinFps,
                            kMaxFps, value);
            }
        } else if (key == "loop") {
            if (value != "0" && value != "1") {
                return fail(ErrorCode::InvalidArgument, "replay: loop must be 0 or 1, got '{}'",
                            value);
            }
            o.loop = value == "1";
        } else if (key == "fault") {
            std::stringstream faults(value);
            std::string fault;
            while (std::getline(faults, fault, ',')) {
                const auto at = fault.find('@');
                const std::string kind = fault.substr(0, at);
                std::uint64_t n = 0;
                const char* first =
                    fault.data() + (at == std::string::npos ? fault.size() : at + 1);
                const auto [end, ec] = std::from_chars(first, fault.data() + fault.size(), n);
                if (at == std::string::npos || ec != std::errc() ||
                    end != fault.data() + fault.size()) {
                    return fail(ErrorCode::InvalidArgument, "replay: fault '{}' must be KIND@N",
                                fault);
                }
                static const std::map<std::string, FaultKind> kinds{
                    {"drop", FaultKind::Drop},
                    {"stall", FaultKind::Stall},
                    {"corrupt", FaultKind::Corrupt},
                    {"disconnect", FaultKind::Disconnect}};
                const auto k = kinds.find(kind);
                if (k == kinds.end()) {
                    return fail(ErrorCode::InvalidArgument,
                                "replay: fault kind '{}' is unknown (valid: drop, stall, corrupt, "
                                "disconnect)",
                                kind);
                }
                o.faults.emplace(n, k->second);
            }
        } else {
            return fail(ErrorCode::InvalidArgument,
                        "replay: option '{}' is unknown (valid: fps, loop, fault)", key);
        }
    }
    return o;
}

Result<std::vector<Source>> listSources(const fs::path& path) {
    auto files = pipeline::expandSliceInputs({path});
    if (!files) {
        return tl::unexpected(files.error().withContext("replay"));
    }
    // Sidecar hints.
    const fs::path dir = fs::is_directory(path) ? path : path.parent_path();
    std::string text;
    if (std::ifstream in(dir / "replay.json"); in) {
        std::ostringstream read;
        read << in.rdbuf();
        text = read.str();
    }
    auto hints = ReplayHints::parse(text, (dir / "replay.json").string());
    if (!hints) {
        return tl::unexpected(hints.error());
    }
    std::vector<Source> sources;
    for (const auto& file : *files) {
        auto pages = pipeline::countSections(file);
        if (!pages) {
            return tl::unexpected(pages.error().withContext("replay"));
        }
        for (int page = 0; page < *pages; ++page) {
            const std::string name = file.filename().string();
            auto thickness = hints->hint(name, "thickness_um");
            auto pixelSize = hints->hint(name, "pixel_size_um");
            if (!thickness || !pixelSize) {
                return tl::unexpected(!thickness ? thickness.error() : pixelSize.error());
            }
            sources.push_back({file, page, *thickness, *pixelSize});
        }
    }
    return sources;
}

// Converts a pipeline image to the requested pixel format.
cv::Mat convert(const cv::Mat& image, PixelFormat format) {
    cv::Mat gray = pipeline::grayOf(image);
    switch (format) {
        case PixelFormat::RGB8: {
            if (image.channels() == 3) {
                return image;
            }
            cv::Mat eight = gray;
            if (gray.depth() == CV_16U) {
                gray.convertTo(eight, CV_8U, 255.0 / 65535.0);
            }
            cv::Mat rgb;
            cv::cvtColor(eight, rgb, cv::COLOR_GRAY2RGB);
            return rgb;
        }
        case PixelFormat::Mono16: {
            if (gray.depth() == CV_16U) {
                return gray;
            }
            cv::Mat sixteen;
            gray.convertTo(sixteen, CV_16U, 257.0);
            return sixteen;
        }
        case PixelFormat::Mono8:
            break;
    }
    if (gray.depth() == CV_8U) {
        return gray;
    }
    cv::Mat eight;
    gray.convertTo(eight, CV_8U, 255.0 / 65535.0);
    return eight;
}

class ReplayCamera final : public Camera {
  public:
    ReplayCamera(CameraInfo info, std::vector<Source> sources, ReplayOptions options, cv::Size size)
        : Camera(std::move(info)),
          sources_(std::move(sources)),
          options_(std::move(options)),
          size_(size) {}

  protected:
    ConfigStatus validateDevice(CameraConfig& config) const override {
        // Every format is served by conversion; the size is the files' size.
        ConfigStatus status = ConfigStatus::Valid;
        if ((config.width != 0 && config.width != size_.width) ||
            (config.height != 0 && config.height != size_.height)) {
            status = ConfigStatus::Adjusted;
        }
        config.width = size_.width;
        config.height = size_.height;
        if (config.frameRate == 0 && options_.fps > 0) {
            config.frameRate = options_.fps;
        }
        // Files have no exposure or gain to set: what a slice records is 0, "unknown".
        if (config.exposureUs != 0 || config.gainDb != 0) {
            status = ConfigStatus::Adjusted;
        }
        config.exposureUs = 0;
        config.gainDb = 0;
        return status;
    }

    Status configureDevice(const CameraConfig& config) override {
        format_ = config.format;
        fps_ = config.frameRate;
        softwareTrigger_ = config.softwareTrigger;
        return {};
    }

    Status triggerDevice() override {
        ++pendingTriggers_;
        return {};
    }

    Status startDevice() override {
        if (disconnected_) {
            return fail(ErrorCode::Unavailable, "{}: the camera is gone; reopen it", info().uri);
        }
        // The frame counter starts again, as a camera's does; the position in the files stays
        // (the section under the microscope does not change when the camera is restarted, e.g.
        // for new settings). A camera opened anew starts at the first file.
        sequence_ = 0;
        pendingTriggers_ = 0;
        stalled_.clear();
        started_ = Clock::now();
        return {};
    }

    void stopDevice() override {}

    Result<Frame> grabDevice(std::chrono::milliseconds timeout) override {
        if (softwareTrigger_) {
            if (pendingTriggers_ == 0) {
                std::this_thread::sleep_for(timeout);  // no trigger, no frame
                return fail(ErrorCode::Timeout, "{}: no frame within {} ms (waiting for a trigger)",
                            info().uri, timeout.count());
            }
            --pendingTriggers_;
        }
        for (;;) {
            if (!options_.loop && position_ >= sources_.size()) {
                std::this_thread::sleep_for(timeout);  // the stream ended: nothing arrives
                return fail(ErrorCode::Timeout, "{}: no frame within {} ms (end of the replay)",
                            info().uri, timeout.count());
            }
            const std::uint64_t n = sequence_;
            const auto faults = options_.faults.equal_range(n);
            bool drop = false;
            for (auto f = faults.first; f != faults.second; ++f) {
                switch (f->second) {
                    case FaultKind::Disconnect:
                        disconnected_ = true;
                        return fail(ErrorCode::Unavailable,
                                    "{}: camera disconnected before frame {}", info().uri, n);
                    case FaultKind::Stall:
                        if (stalled_.insert(n).second) {
                            std::this_thread::sleep_for(timeout);
                            return fail(ErrorCode::Timeout, "{}: no frame within {} ms", info().uri,
                                        timeout.count());
                        }
                        break;
                    case FaultKind::Drop:
                        drop = true;
                        break;
                    case FaultKind::Corrupt:
                        break;
                }
            }
            const Source& source = sources_[position_ % sources_.size()];
            ++position_;
            ++sequence_;
            if (drop) {
                continue;  // lost on the way: the next frame shows the gap
            }
            if (fps_ > 0) {
                const auto due =
                    started_ + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(static_cast<double>(n) / fps_));
                if (due > Clock::now() + timeout) {
                    std::this_thread::sleep_for(timeout);
                    --position_;
                    --sequence_;
                    return fail(ErrorCode::Timeout, "{}: no frame within {} ms", info().uri,
                                timeout.count());
                }
                std::this_thread::sleep_until(due);
            }
            for (auto f = faults.first; f != faults.second; ++f) {
                if (f->second == FaultKind::Corrupt) {
                    return fail(ErrorCode::DataLoss, "{}: frame {} ({}) arrived corrupt",
                                info().uri, n, source.file.filename().string());
                }
            }
            return frameOf(source, n);
        }
    }

    // What is under the microscope: the file the next grab delivers, not taken (a capture after
    // a preview stores the section the preview showed).
    Result<Frame> previewDevice(std::chrono::milliseconds timeout) override {
        if (disconnected_) {
            return fail(ErrorCode::Unavailable, "{}: the camera is gone; reopen it", info().uri);
        }
        if (!options_.loop && position_ >= sources_.size()) {
            std::this_thread::sleep_for(timeout);
            return fail(ErrorCode::Timeout, "{}: no frame within {} ms (end of the replay)",
                        info().uri, timeout.count());
        }
        return frameOf(sources_[position_ % sources_.size()], sequence_);
    }

  private:
    // Frame `n` of the stream, read from `source`.
    Result<Frame> frameOf(const Source& source, std::uint64_t n) const {
        auto section = pipeline::readSection(source.file, source.page, source.pixelSizeUm);
        if (!section) {
            return fail(section.error().code() == ErrorCode::NotFound ? ErrorCode::Unavailable
                                                                      : ErrorCode::DataLoss,
                        "{}: frame {}: {}", info().uri, n, section.error().message());
        }
        const cv::Mat* image = &section->image;
        if (image->size() != size_) {
            return fail(ErrorCode::DataLoss, "{}: frame {} ({}) is {}x{}, the stream is {}x{}",
                        info().uri, n, source.file.filename().string(), image->cols, image->rows,
                        size_.width, size_.height);
        }
        auto frame = pipeline::toFrame(convert(*image, format_));
        if (!frame) {
            return tl::unexpected(frame.error());
        }
        frame->sequence = n;
        frame->timestamp = std::chrono::system_clock::now();
        frame->thicknessUm = source.thicknessUm;
        // A whole slide was read at the hint's pixel size, or without one at its finest level
        // that fits, whose pixel size its metadata gives.
        frame->pixelSizeUm = source.pixelSizeUm > 0 ? source.pixelSizeUm : section->pixelSizeUm;
        return frame;
    }

    std::vector<Source> sources_;
    ReplayOptions options_;
    cv::Size size_;
    PixelFormat format_ = PixelFormat::Mono8;
    double fps_ = 0;
    bool softwareTrigger_ = false;
    int pendingTriggers_ = 0;
    std::uint64_t sequence_ = 0;
    std::size_t position_ = 0;
    std::set<std::uint64_t> stalled_;
    Clock::time_point started_{};
    bool disconnected_ = false;
};

class ReplayDriver final : public Driver {
  public:
    std::string_view name() const override { return "replay"; }
    std::vector<CameraInfo> enumerate() const override { return {}; }

    Result<std::unique_ptr<Camera>> open(std::string_view target) const override {
        const auto question = target.find('?');
        const fs::path path{std::string(target.substr(0, question))};
        auto options =
            parseQuery(question == std::string_view::npos ? "" : target.substr(question + 1));
        if (!options) {
            return tl::unexpected(options.error());
        }
        auto sources = listSources(path);
        if (!sources) {
            return tl::unexpected(sources.error());
        }
        auto section = pipeline::readSection(sources->front().file, sources->front().page,
                                             sources->front().pixelSizeUm);
        if (!section) {
            return tl::unexpected(section.error().withContext("replay"));
        }
        const cv::Mat* first = &section->image;
        CameraInfo info;
        info.uri = "replay:" + std::string(target);
        info.model = "replay";
        info.serial = path.filename().string();
        info.formats = {PixelFormat::Mono8, PixelFormat::Mono16, PixelFormat::RGB8};
        info.nativeFormat = pipeline::pixelFormatOf(*first);
        info.maxWidth = first->cols;
        info.maxHeight = first->rows;
        return std::unique_ptr<Camera>(new ReplayCamera(std::move(info), std::move(*sources),
                                                        std::move(*options), first->size()));
    }
};

}  // namespace

std::unique_ptr<Driver> makeReplayDriver() {
    return std::make_unique<ReplayDriver>();
}

}  // namespace microvol::drivers
