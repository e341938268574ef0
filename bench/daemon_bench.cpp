// The daemon end to end, through the real microvold on a Unix socket:
//   BM_Ingest: the 35 sample sections captured through a replay camera and processed into the
//     live volume (capture, store, 2D chain, registration, new volume version per slice), as
//     slices/s from the first capture until the volume holds all of them; /whole_chain:1 with
//     the paper's whole chain per session (nuclei segmentation and tissue zones);
//   BM_RenderLatency: one 512x512 Drebin render of that volume per iteration, from 1, 4 and 16
//     client threads at once: the mean time per render as each client sees it, queueing behind
//     the others included (the daemon renders two at a time, each over all cores);
//   BM_Restart: microvold restarted on a data directory holding one such session, until its
//     volume holds every slice again; /reuse:1 as it is (the stored pairwise registrations
//     reused), /reuse:0 with them deleted first (every slice registered again, as every restart
//     did before issue 18).
//   BM_RestartDeep: the same at depth — a session of 200 and 1,000 synthetic 1280×1024 sections
//     (8-bit PNGs through ImportSlice; tests/tools/synthetic_volume.h), processed, then
//     microvold restarted until its volume holds them all again (the placed planes kept on disk
//     read back, daemon/session/plane_cache.h, or deleted first: planes:0); per_section_ms is
//     the restart's cost per section, ingest_slices_s the first processing's rate; cold:1 with
//     every file of the data directory evicted from the page cache before each restart (synced,
//     then posix_fadvise DONTNEED, as vmtouch -e does), so that it is read from the disk —
//     resident_after_eviction is the share of those bytes mincore still found cached.
//   BM_EditDeep: an expert's transform in the middle of 200 such sections, until the rebuilt
//     volume is served (planes as BM_RestartDeep's).

#include <benchmark/benchmark.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>

#include <sqlite3.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/daemon_process.h"
#include "tests/tools/synthetic_volume.h"

namespace microvol {
namespace {

constexpr int kSlices = 35;

// One daemon for the whole run, with a session whose volume holds the sample series.
struct LiveDaemon {
    // `name`: which daemon of this run (its data directory's name).
    explicit LiveDaemon(const std::string& name = "daemon")
        : dir(std::filesystem::temp_directory_path() /
              ("microvol-bench-" + name + "-" + std::to_string(::getpid()))) {
        std::filesystem::remove_all(dir);
        std::filesystem::create_directories(dir);
        daemon = std::make_unique<testing::Daemon>(dir);
    }
    ~LiveDaemon() {
        daemon.reset();
        std::filesystem::remove_all(dir);
    }

    std::filesystem::path dir;
    std::unique_ptr<testing::Daemon> daemon;
    std::int64_t session = 0;

    // `wholeChain`: the paper's whole chain (nuclei segmentation at Otsu's threshold, tissue
    // zones with the paper's Table 1) instead of the median alone.
    std::int64_t newSession(bool wholeChain = false) {
        v1::CreateSessionRequest request;
        if (wholeChain) {
            request.mutable_processing()->mutable_segmentation()->set_min_size(10);
            request.mutable_processing()->mutable_zones();
        }
        request.set_specimen("bench");
        request.set_pixel_size_um(4);
        request.set_default_thickness_um(50);
        request.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
        v1::Session created;
        (void)daemon->stub().CreateSession(testing::context().get(), request, &created);
        return created.id();
    }
    // Waits until session `id` serves a volume of `slices` slices newer than version `after`.
    bool waitForVolume(std::int64_t id, std::uint64_t slices, std::uint64_t after = 0) {
        grpc::ClientContext context;
        v1::WatchEventsRequest watch;
        watch.set_session_id(id);
        auto reader = daemon->stub().WatchEvents(&context, watch);
        v1::Event event;
        reader->Read(&event);  // "watching": from here nothing is missed
        v1::GetSessionRequest get;
        get.set_id(id);
        v1::Session state;
        bool done = daemon->stub().GetSession(testing::context().get(), get, &state).ok() &&
                    state.volume_version() > after && state.volume_slices() == slices;
        while (!done && reader->Read(&event)) {
            done = event.kind() == "volume" && event.volume_version() > after &&
                   event.count() == slices;
        }
        context.TryCancel();
        (void)reader->Finish();
        return done;
    }
    // Captures the series into `id` and waits until all is processed.
    bool ingest(std::int64_t id) {
        for (int k = 0; k < kSlices; ++k) {
            v1::CaptureSliceRequest request;
            request.set_session_id(id);
            v1::Slice slice;
            if (!daemon->stub().CaptureSlice(testing::context().get(), request, &slice).ok()) {
                return false;
            }
        }
        return waitForVolume(id, kSlices);
    }
};

LiveDaemon& live() {
    static LiveDaemon instance;
    return instance;
}

// state.range(0) = 1: sessions with the whole chain (segmentation and zones).
void BM_Ingest(benchmark::State& state) {
    auto& d = live();
    const bool wholeChain = state.range(0) != 0;
    for (auto _ : state) {
        const std::int64_t id = d.newSession(wholeChain);
        if (!d.ingest(id)) {
            state.SkipWithError("ingest failed");
            return;
        }
        if (!wholeChain) {
            d.session = id;  // the render benchmarks' volume
        }
    }
    state.counters["slices/s"] = benchmark::Counter(double(kSlices) * double(state.iterations()),
                                                    benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Ingest)
    ->ArgName("whole_chain")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(3);

void BM_RenderLatency(benchmark::State& state) {
    auto& d = live();
    if (d.session == 0) {
        state.SkipWithError("no volume: BM_Ingest must run first");
        return;
    }
    v1::RenderRequest request;
    request.set_session_id(d.session);
    request.mutable_parameters()->set_width(512);
    request.mutable_parameters()->set_height(512);
    request.mutable_parameters()->set_classifier("drebin");
    request.mutable_parameters()->set_azimuth_deg(30);
    request.mutable_parameters()->set_elevation_deg(30);
    double totalSeconds = 0;
    std::int64_t renders = 0;
    for (auto _ : state) {
        // Each client times its own calls: the latency it sees, queueing behind the others
        // included (Google Benchmark's real time would divide the wall time by all iterations).
        const auto start = std::chrono::steady_clock::now();
        v1::RenderResponse response;
        const auto status = d.daemon->stub().Render(
            testing::context(std::chrono::seconds(120)).get(), request, &response);
        if (!status.ok()) {
            state.SkipWithError(status.error_message().c_str());
            return;
        }
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        state.SetIterationTime(seconds);
        totalSeconds += seconds;
        ++renders;
    }
    // Google Benchmark divides multi-threaded times by the thread count; this counter is the
    // plain mean latency one client saw, averaged over the clients.
    state.counters["latency_ms"] = benchmark::Counter(
        renders > 0 ? 1e3 * totalSeconds / double(renders) : 0.0, benchmark::Counter::kAvgThreads);
}
BENCHMARK(BM_RenderLatency)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->MinTime(3.0)
    ->Threads(1)
    ->Threads(4)
    ->Threads(16);

// state.range(0) = 0: the stored registrations deleted before each start.
void BM_Restart(benchmark::State& state) {
    LiveDaemon d("restart");
    const std::int64_t id = d.newSession();
    if (!d.ingest(id)) {
        state.SkipWithError("ingest failed");
        return;
    }
    for (auto _ : state) {
        state.PauseTiming();
        d.daemon.reset();
        if (state.range(0) == 0) {
            sqlite3* db = nullptr;
            if (sqlite3_open((d.dir / "catalog.sqlite").c_str(), &db) != SQLITE_OK ||
                sqlite3_exec(db, "DELETE FROM registrations;", nullptr, nullptr, nullptr) !=
                    SQLITE_OK) {
                state.SkipWithError("cannot clear the stored registrations");
            }
            sqlite3_close(db);
        }
        state.ResumeTiming();
        d.daemon = std::make_unique<testing::Daemon>(d.dir);
        if (!d.waitForVolume(id, kSlices)) {
            state.SkipWithError("the volume was not rebuilt");
            return;
        }
    }
}
BENCHMARK(BM_Restart)
    ->ArgName("reuse")
    ->Arg(1)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(3);

// Imports `sections` synthetic 1280×1024 sections into session `id` and waits until they are
// processed; the seconds it took (0: failed).
double importSynthetic(LiveDaemon& d, std::int64_t id, int sections) {
    testing::SyntheticVolumeOptions o;
    o.width = 1280;
    o.height = 1024;
    o.depth = 44;
    o.nuclei = o.width * o.height / 3000;
    const pipeline::Volume planes = testing::makeSyntheticVolume(o);
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < sections; ++k) {
        std::vector<std::uint8_t> png;
        cv::imencode(".png", planes.slice(k % planes.depth()), png);
        v1::ImportSliceRequest request;
        request.set_session_id(id);
        request.set_image(std::string(png.begin(), png.end()));
        request.set_name("synthetic-" + std::to_string(k) + ".png");
        v1::Slice slice;
        if (!d.daemon->stub().ImportSlice(testing::context().get(), request, &slice).ok()) {
            return 0;
        }
    }
    if (!d.waitForVolume(id, static_cast<std::uint64_t>(sections))) {
        return 0;
    }
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Session `id`'s placed planes on disk (daemon/session/plane_cache.h), removed: the next rebuild
// makes every slice from the store, as before they were kept.
void forgetPlacedPlanes(LiveDaemon& d, std::int64_t id) {
    std::filesystem::remove_all(d.dir / "sessions" / std::to_string(id) / "placed");
}

// The share of the bytes of `dir`'s files in the page cache (mincore on each file mapped).
double residentShare(const std::filesystem::path& dir) {
    const long page = sysconf(_SC_PAGESIZE);
    std::uintmax_t resident = 0;
    std::uintmax_t total = 0;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
        if (!entry.is_regular_file() || entry.file_size() == 0) {
            continue;
        }
        const int fd = ::open(entry.path().c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) {
            continue;
        }
        const auto size = static_cast<std::size_t>(entry.file_size());
        void* mapped = ::mmap(nullptr, size, PROT_READ, MAP_SHARED, fd, 0);
        if (mapped != MAP_FAILED) {
            std::vector<unsigned char> pages((size + page - 1) / page);
            if (::mincore(mapped, size, pages.data()) == 0) {
                for (const unsigned char p : pages) {
                    resident += (p & 1) != 0 ? static_cast<std::uintmax_t>(page) : 0;
                }
                total += pages.size() * static_cast<std::uintmax_t>(page);
            }
            ::munmap(mapped, size);
        }
        ::close(fd);
    }
    return total == 0 ? 0.0 : static_cast<double>(resident) / static_cast<double>(total);
}

// Every file of `dir` out of the page cache, as far as the kernel lets: synced first (only
// clean pages can be dropped), then POSIX_FADV_DONTNEED.
void evictFromPageCache(const std::filesystem::path& dir) {
    for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
        if (!entry.is_regular_file()) {
            continue;
        }
        const int fd = ::open(entry.path().c_str(), O_RDONLY | O_CLOEXEC);
        if (fd >= 0) {
            (void)::fdatasync(fd);
            (void)::posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
            ::close(fd);
        }
    }
}

// range(0) sections; range(1) = 0: the placed planes on disk deleted before each restart (the
// restart as it was before they were kept, in the same run); range(2) = 1: the data directory
// evicted from the page cache before each restart (a cold start: after a reboot).
void BM_RestartDeep(benchmark::State& state) {
    const auto sections = static_cast<int>(state.range(0));
    LiveDaemon d("restart-deep");
    const std::int64_t id = d.newSession();
    const double ingest = importSynthetic(d, id, sections);
    if (ingest == 0) {
        state.SkipWithError("ingest failed");
        return;
    }
    double restart = 0;
    double resident = 0;
    for (auto _ : state) {
        state.PauseTiming();
        d.daemon.reset();
        if (state.range(1) == 0) {
            forgetPlacedPlanes(d, id);
        }
        if (state.range(2) == 1) {
            evictFromPageCache(d.dir);
            resident += residentShare(d.dir);
        }
        state.ResumeTiming();
        const auto begun = std::chrono::steady_clock::now();
        d.daemon = std::make_unique<testing::Daemon>(d.dir);
        if (!d.waitForVolume(id, static_cast<std::uint64_t>(sections))) {
            state.SkipWithError("the volume was not rebuilt");
            return;
        }
        restart += std::chrono::duration<double>(std::chrono::steady_clock::now() - begun).count();
    }
    state.counters["per_section_ms"] =
        1e3 * restart / static_cast<double>(state.iterations()) / sections;
    state.counters["ingest_slices_s"] = sections / ingest;
    if (state.range(2) == 1) {
        state.counters["resident_after_eviction"] =
            resident / static_cast<double>(state.iterations());
    }
}
BENCHMARK(BM_RestartDeep)
    ->ArgNames({"sections", "planes", "cold"})
    ->Args({200, 1, 0})
    ->Args({200, 0, 0})
    ->Args({200, 1, 1})
    ->Args({200, 0, 1})
    ->Args({1000, 1, 0})
    ->Args({1000, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

// An expert's correction in the middle of a deep series (issue 18: edits rebuild what depends on
// them): slice sections/2's transform nudged by half a pixel, until the rebuilt volume is served.
// range(1) as BM_RestartDeep's.
void BM_EditDeep(benchmark::State& state) {
    const auto sections = static_cast<int>(state.range(0));
    LiveDaemon d("edit-deep");
    const std::int64_t id = d.newSession();
    if (importSynthetic(d, id, sections) == 0) {
        state.SkipWithError("ingest failed");
        return;
    }
    double sign = 1;
    for (auto _ : state) {
        state.PauseTiming();
        if (state.range(1) == 0) {
            forgetPlacedPlanes(d, id);
        }
        v1::GetSessionRequest get;
        get.set_id(id);
        v1::Session before;
        (void)d.daemon->stub().GetSession(testing::context().get(), get, &before);
        state.ResumeTiming();
        v1::SetTransformRequest edit;
        edit.set_session_id(id);
        edit.set_index(sections / 2);
        edit.mutable_nudge()->set_tx(0.5 * sign);
        sign = -sign;
        v1::Registration registration;
        if (!d.daemon->stub().SetTransform(testing::context().get(), edit, &registration).ok() ||
            !d.waitForVolume(id, static_cast<std::uint64_t>(sections), before.volume_version())) {
            state.SkipWithError("the edit was not rebuilt");
            return;
        }
    }
}
BENCHMARK(BM_EditDeep)
    ->ArgNames({"sections", "planes"})
    ->Args({200, 1})
    ->Args({200, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

}  // namespace
}  // namespace microvol

BENCHMARK_MAIN();
