// microvol process INPUTS... -o OUTDIR: the 2D chain over a whole series, slices in parallel.
// One threshold serves the whole series, as in the paper: the given one, or Otsu's suggestion on
// the first slice. Every slice that can be processed is written; each failure is reported by
// file, and the exit status is non-zero if any slice failed. With --outlines the slices take tissue
// zones (series_zones.h); zones carried from one slice to the next need every slice before, so
// then a slice that cannot be read or processed stops the command (those before it are written).
// The slices in flight at once are bounded by the workers and by --max-memory (slicesInFlight).

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/chain_options.h"
#include "daemon/cli/offline/series_zones.h"
#include "pipeline/build/series_builder.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"

namespace microvol::cli {

namespace {

namespace fs = std::filesystem;

struct ProcessOptions {
    std::vector<std::string> inputs;
    std::string outputDir;
    ChainOptions chain;
    ZoneOptions zones;
    int threads = 0;
    double maxMemoryMbytes = 0;  // 0: a quarter of the memory the process may take (the machine's,
                                 // or its control group's limit)
    bool previews = false;
    double pixelSize = 0;  // to read whole slides at; 0 = each slide's finest level that fits
};

struct SliceSummary {
    std::string source;
    int objects = -1;
    int objectPixels = -1;
    std::string error;
    double pixelSizeUm = 0;  // a whole slide's, as read; 0 for a flat image
};

// Writes one processed slice (and its mask, zones, preview) and summarises it.
SliceSummary writeOne(const fs::path& source, const cv::Mat& raw,
                      const pipeline::ProcessedSlice& processed, int index, const fs::path& outDir,
                      bool preview, const cv::Mat* zones) {
    SliceSummary summary;
    summary.source = source.string();
    const std::string stem = fmt::format("{:04}", index);
    std::vector<std::pair<fs::path, cv::Mat>> outputs{
        {outDir / "processed" / (stem + ".png"), processed.image},
        {outDir / "masks" / (stem + ".png"), processed.mask}};
    if (zones != nullptr) {
        outputs.emplace_back(outDir / "zones" / (stem + ".png"), *zones);
    }
    if (preview) {
        auto overlay = pipeline::segmentationPreview(raw, processed.mask, {});
        if (!overlay) {
            summary.error = overlay.error().message();
            return summary;
        }
        outputs.emplace_back(outDir / "previews" / (stem + ".png"), *overlay);
    }
    for (const auto& [path, image] : outputs) {
        if (auto ok = pipeline::writeImage(path, image); !ok) {
            summary.error = ok.error().message();
            return summary;
        }
    }
    cv::Mat labels;
    summary.objects = cv::connectedComponents(processed.mask, labels, 8, CV_32S) - 1;
    summary.objectPixels = cv::countNonZero(processed.mask);
    return summary;
}

// What one slice in flight takes: its image read, the chain's working images and results, and
// with zones the zoned slice, ~13-14 bytes a pixel measured for 2048² RGB and 16-bit gray
// sections alike (one worker against two: the peak's growth per slice); with a preview the
// raw image is kept for its overlay besides.
std::uint64_t inFlightBytes(const cv::Mat& first, bool preview) {
    constexpr std::uint64_t kWorkingBytesPerPixel = 16;
    const std::uint64_t pixels = first.total();
    return pixels * kWorkingBytesPerPixel + (preview ? pixels * first.elemSize() : 0);
}

// How many slices go through the chain at once: twice the workers with zones (each worker busy
// while the series builder takes the next slice), one each without; fewer where the budget does
// not hold them at `sliceBytes` each, and at least one.
std::size_t slicesInFlight(int workers, bool zones, std::uint64_t budgetBytes,
                           std::uint64_t sliceBytes) {
    const auto wanted = static_cast<std::uint64_t>(workers) * (zones ? 2 : 1);
    const std::uint64_t fit = sliceBytes == 0 ? wanted : budgetBytes / sliceBytes;
    return static_cast<std::size_t>(std::max<std::uint64_t>(1, std::min(wanted, fit)));
}

// Without zones every slice is independent: read, processed and written on its own.
SliceSummary processOne(const fs::path& source, int index, const pipeline::SliceChainParams& params,
                        const fs::path& outDir, bool preview, double pixelSize) {
    auto raw = pipeline::readSection(source, 0, pixelSize);
    if (!raw) {
        return SliceSummary{source.string(), -1, -1, raw.error().message()};
    }
    auto processed = pipeline::processSlice(raw->image, params, index);
    if (!processed) {
        return SliceSummary{source.string(), -1, -1, processed.error().message()};
    }
    auto summary = writeOne(source, raw->image, *processed, index, outDir, preview, nullptr);
    summary.pixelSizeUm = raw->pixelSizeUm;
    return summary;
}

// With zones a slice may take its predecessor's (series_zones.h), so the slices go through the
// series builder in order (registration, affine, to the first slice; then finished with their
// zones), as `build` adds them. They stream: each slice is read and through the chain's first
// half in parallel, added to the builder in order, and written in parallel, with a few slices in
// flight, so memory does not grow with the series. A slice's zones are final once it is added
// (they come from its own outlines or its predecessor's zones through the pair's registration).
// Returns the slices' summaries and zone sources, or the error that stops the series: the first
// slice, in order, that cannot be read or processed (the slices before it are written).
struct ZonedRun {
    std::vector<SliceSummary> summaries;
    std::vector<std::string> sources;
};
Result<ZonedRun> processZoned(const std::vector<fs::path>& files,
                              const pipeline::SliceChainParams& params, const ZoneOptions& zones,
                              const fs::path& outDir, bool preview, double pixelSize,
                              std::size_t tokens, const std::function<void()>& sliceWritten) {
    const std::size_t n = files.size();
    // One slice on its way through the pipeline.
    struct InFlight {
        std::size_t k = 0;
        cv::Mat raw;
        double pixelSizeUm = 0;
        pipeline::PreparedSlice prepared;
        pipeline::ProcessedSlice unzoned;
        pipeline::StackSlice zoned;
        std::optional<Error> error;
    };
    using Token = std::shared_ptr<InFlight>;
    ZonedRun run{std::vector<SliceSummary>(n), std::vector<std::string>(n)};
    std::optional<SeriesOutlines> outlines;
    std::optional<pipeline::SeriesBuilder> builder;
    std::optional<Error> failed;        // the first slice, in order, that stopped the series
    std::atomic<bool> stopping{false};  // read by the first stage
    std::size_t next = 0;
    // Add to the builder in order: the first slice makes it (its size sets the outlines').
    const auto addInOrder = [&](InFlight& slice) -> Status {
        const int index = static_cast<int>(slice.k);
        if (!builder) {
            auto read = seriesOutlines(zones, n, slice.unzoned.image);
            if (!read) {
                return tl::unexpected(read.error());
            }
            outlines = std::move(*read);
            pipeline::SeriesBuilder::Params builderParams;
            builderParams.zones = true;
            builderParams.zoneTableJson = outlines->tableJson;
            builder.emplace(builderParams);
        }
        pipeline::SeriesBuilder::Slice added;
        added.index = index;
        added.prepared = &slice.prepared;
        added.processed = &slice.unzoned;
        added.chain = &params;
        auto own = outlinesOf(*outlines, index, slice.unzoned.image);
        if (!own) {
            return tl::unexpected(own.error());
        }
        added.ownZones = std::move(*own);
        auto pending = builder->add(added);
        if (!pending) {
            return tl::unexpected(pending.error().withContext("zones: registration"));
        }
        run.sources[slice.k] = pending->zonesSource;
        builder->commit(std::move(*pending));
        slice.zoned = builder->stackSlice(slice.k);
        builder->release(slice.k);
        slice.prepared = {};  // only the zoned slice (and the raw one, for a preview) goes on
        slice.unzoned = {};
        return {};
    };
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, Token>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& control) -> Token {
                                          if (next == n || stopping) {
                                              control.stop();
                                              return nullptr;
                                          }
                                          auto slice = std::make_shared<InFlight>();
                                          slice->k = next++;
                                          return slice;
                                      }) &
            tbb::make_filter<Token, Token>(
                tbb::filter_mode::parallel,
                [&](Token slice) {
                    const int index = static_cast<int>(slice->k);
                    const fs::path& file = files[slice->k];
                    auto section = pipeline::readSection(file, 0, pixelSize);
                    auto half =
                        section ? pipeline::prepareSlice(section->image, params, index)
                                : Result<pipeline::PreparedSlice>(tl::unexpected(section.error()));
                    auto unzoned =
                        half ? pipeline::finishSlice(*half, params, index)
                             : Result<pipeline::ProcessedSlice>(tl::unexpected(half.error()));
                    if (!unzoned) {
                        slice->error = unzoned.error().withContext(file.string());
                        return slice;
                    }
                    if (preview) {  // the raw slice only for its overlay: not held otherwise
                        slice->raw = std::move(section->image);
                    }
                    slice->pixelSizeUm = section->pixelSizeUm;
                    slice->prepared = std::move(*half);
                    slice->unzoned = std::move(*unzoned);
                    return slice;
                }) &
            tbb::make_filter<Token, Token>(tbb::filter_mode::serial_in_order,
                                           [&](Token slice) -> Token {
                                               if (failed) {
                                                   return nullptr;
                                               }
                                               if (!slice->error) {
                                                   if (auto ok = addInOrder(*slice); !ok) {
                                                       slice->error = ok.error();
                                                   }
                                               }
                                               if (slice->error) {
                                                   failed = std::move(slice->error);
                                                   stopping = true;
                                                   return nullptr;
                                               }
                                               return slice;
                                           }) &
            tbb::make_filter<Token, void>(tbb::filter_mode::parallel, [&](Token slice) {
                if (!slice) {
                    return;
                }
                const pipeline::ProcessedSlice image{slice->zoned.image, slice->zoned.nuclei};
                auto& summary = run.summaries[slice->k];
                summary = writeOne(files[slice->k], slice->raw, image, static_cast<int>(slice->k),
                                   outDir, preview, &slice->zoned.zones);
                summary.pixelSizeUm = slice->pixelSizeUm;
                sliceWritten();
            }));
    if (failed) {
        return tl::unexpected(*failed);
    }
    return run;
}

int runProcess(const ProcessOptions& o) {
    constexpr std::string_view kName = "process";
    std::vector<fs::path> inputs(o.inputs.begin(), o.inputs.end());
    auto files = pipeline::expandSliceInputs(inputs);
    if (!files) {
        return reportError(kName, files.error());
    }
    if (o.threads < 0) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        fmt::format("threads must be >= 0, got {}", o.threads)));
    }
    if (!(o.pixelSize >= 0) || o.pixelSize > 1000) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        fmt::format("pixel size must be >= 0 µm (0: a slide's "
                                                    "finest level that fits), got {}",
                                                    o.pixelSize)));
    }
    if (!(o.maxMemoryMbytes >= 0) || !std::isfinite(o.maxMemoryMbytes)) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        fmt::format("--max-memory must be >= 0 MiB (0: the "
                                                    "default budget), got {}",
                                                    o.maxMemoryMbytes)));
    }
    auto first = pipeline::readSection(files->front(), 0, o.pixelSize);
    if (!first) {
        return reportError(kName, first.error());
    }
    auto chain = resolveChain(o.chain, first->image);
    const std::uint64_t sliceBytes = inFlightBytes(first->image, o.previews);
    first->image.release();  // a whole slide's section can be large
    if (!chain) {
        return reportError(kName, chain.error());
    }
    const fs::path outDir = o.outputDir;
    std::error_code ec;
    for (const char* sub : {"processed", "masks", "previews", "zones"}) {
        const std::string name(sub);
        if ((name != "previews" || o.previews) && (name != "zones" || o.zones.enabled())) {
            fs::create_directories(outDir / sub, ec);
            if (ec) {
                return reportError(
                    kName, Error(ErrorCode::Io,
                                 fmt::format("{}: {}", (outDir / sub).string(), ec.message())));
            }
        }
    }

    // Slices are independent, so the results do not depend on the thread count. OpenCV's own
    // threads would compete with TBB's here; slices are the unit of parallelism.
    cv::setNumThreads(1);
    std::vector<SliceSummary> summaries(files->size());
    std::vector<std::string> zoneSources;
    tbb::task_arena arena(o.threads == 0 ? tbb::task_arena::automatic : o.threads);
    constexpr std::uint64_t kMiB = 1 << 20;
    const std::uint64_t budget = o.maxMemoryMbytes > 0
                                     ? static_cast<std::uint64_t>(o.maxMemoryMbytes * kMiB)
                                     : defaultVolumeMemoryBytes();
    const int workers = arena.max_concurrency();
    const std::size_t inFlight = slicesInFlight(workers, o.zones.enabled(), budget, sliceBytes);
    if (inFlight < static_cast<std::size_t>(workers)) {  // said: fewer slices than cores at once
        fmt::print(stderr,
                   "microvol process: {} slice{} at a time ({} workers): a slice takes about {} "
                   "MiB and the budget (--max-memory) is {} MiB\n",
                   inFlight, inFlight == 1 ? "" : "s", workers, (sliceBytes + kMiB - 1) / kMiB,
                   budget / kMiB);
    }
    // On a terminal: the slices written, with the time left at the rate so far.
    TerminalProgress progress("process");
    std::mutex progressMutex;  // slices are written in parallel
    std::uint64_t written = 0;
    const std::function<void()> sliceWritten = [&] {
        std::lock_guard lock(progressMutex);
        progress.update("processing, slice", ++written, files->size());
    };
    if (o.zones.enabled()) {
        Result<ZonedRun> run = tl::unexpected(Error(ErrorCode::Internal, "not run"));
        arena.execute([&] {
            run = processZoned(*files, chain->params, o.zones, outDir, o.previews, o.pixelSize,
                               inFlight, sliceWritten);
        });
        progress.end();  // what follows on lines of its own
        if (!run) {
            return reportError(kName, run.error());
        }
        summaries = std::move(run->summaries);
        zoneSources = std::move(run->sources);
    } else {
        std::size_t next = 0;
        const auto nextSlice = [&](tbb::flow_control& control) -> std::size_t {
            if (next == files->size()) {
                control.stop();
                return 0;
            }
            return next++;
        };
        const auto processAndWrite = [&](std::size_t i) {
            summaries[i] = processOne((*files)[i], static_cast<int>(i), chain->params, outDir,
                                      o.previews, o.pixelSize);
            sliceWritten();
        };
        arena.execute([&] {
            tbb::parallel_pipeline(inFlight, tbb::make_filter<void, std::size_t>(
                                                 tbb::filter_mode::serial_in_order, nextSlice) &
                                                 tbb::make_filter<std::size_t, void>(
                                                     tbb::filter_mode::parallel, processAndWrite));
        });
        progress.end();
    }

    nlohmann::json report;
    report["threshold"] = chain->params.segment->threshold;
    report["threshold_source"] = chain->thresholdSuggested ? "otsu" : "given";
    int failures = 0;
    for (std::size_t i = 0; i < summaries.size(); ++i) {
        const auto& s = summaries[i];
        nlohmann::json entry{{"index", i}, {"source", s.source}};
        if (!zoneSources.empty()) {
            entry["zones_source"] = zoneSources[i];
        }
        if (s.pixelSizeUm > 0) {
            entry["pixel_size_um"] = s.pixelSizeUm;
        }
        if (s.error.empty()) {
            entry["objects"] = s.objects;
            entry["object_pixels"] = s.objectPixels;
        } else {
            entry["error"] = s.error;
            fmt::print(stderr, "microvol process: slice {}: {}\n", i, s.error);
            ++failures;
        }
        report["slices"].push_back(entry);
    }
    const fs::path reportPath = outDir / "series.json";
    if (auto ok = pipeline::writeTextFile(reportPath, report.dump(2)); !ok) {
        return reportError(kName, ok.error());
    }
    fmt::print("{}\n", nlohmann::json{{"slices", summaries.size()},
                                      {"failed", failures},
                                      {"threshold", report["threshold"]},
                                      {"slices_in_flight", inFlight},
                                      {"report", reportPath.string()}}
                           .dump());
    return failures == 0 ? kExitOk : kExitFailure;
}

}  // namespace

Command addProcessCommand(CLI::App& app) {
    auto options = std::make_shared<ProcessOptions>();
    CLI::App* sub = app.add_subcommand("process", "Run the 2D chain over a series of slice images");
    sub->add_option("INPUTS", options->inputs,
                    "Slice images, or directories of them (natural order of names)")
        ->required();
    sub->add_option("-o,--output-dir", options->outputDir,
                    "Writes processed/NNNN.png, masks/NNNN.png (zones/NNNN.png with --outlines) "
                    "and series.json here")
        ->required();
    addChainOptions(*sub, options->chain);
    addZoneOptions(*sub, options->zones);
    sub->add_option("--threads", options->threads, "Worker threads, 0 = one per core")
        ->capture_default_str();
    sub->add_option("--max-memory", options->maxMemoryMbytes,
                    "MiB the slices in flight may take (fewer at once than the workers where "
                    "they do not fit; default: a quarter of the machine's memory or of its "
                    "control group's limit)");
    sub->add_flag("--previews", options->previews, "Also write previews/NNNN.png overlays");
    sub->add_option("--pixel-size", options->pixelSize,
                    "µm per pixel to read whole-slide images at (0 = each slide's finest level "
                    "that fits the image limits)")
        ->capture_default_str();
    return Command{sub, [options] { return runProcess(*options); }};
}

}  // namespace microvol::cli
