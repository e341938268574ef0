// The slice store: round trips, validation, and crash safety under SIGKILL.

#include "daemon/store/slice_store.h"

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <future>
#include <map>
#include <thread>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/io/image.h"
#include "tests/support/scratch.h"

namespace microvol::daemon {
namespace {

namespace fs = std::filesystem;

SessionRecord session() {
    return {0, "mouse brain", "DAB", 20, 0.65, 5, "replay:/data", {}, {}};
}

SliceMetadata metadata(int index, int bits = 16) {
    SliceMetadata m;
    m.index = index;
    m.thicknessUm = 5 + index % 3;
    m.pixelSizeUm = 0.65;
    m.captureTime = std::chrono::system_clock::time_point(std::chrono::seconds(1765500000 + index));
    m.cameraId = "aravis:127.0.0.1";
    m.exposureUs = 8000;
    m.gainDb = 1.5;
    m.bitDepth = bits;
    m.sequence = static_cast<std::uint64_t>(100 + index);
    return m;
}

// Pixels that depend on the slice index, to check what comes back.
Frame frameFor(int index, PixelFormat format = PixelFormat::Mono16, int bits = 0) {
    auto f = Frame::create(format, 40, 30, bits);
    for (std::size_t i = 0; i < f->bytes().size(); ++i) {
        f->bytes()[i] =
            static_cast<std::uint8_t>((i * 7 + static_cast<std::size_t>(index) * 13) % 251);
    }
    return std::move(*f);
}

bool samePixels(const Frame& a, const Frame& b) {
    return a.format() == b.format() && a.width() == b.width() && a.height() == b.height() &&
           std::equal(a.bytes().begin(), a.bytes().end(), b.bytes().begin());
}

class Store : public ::testing::Test {
  protected:
    testing::ScratchDir dir_{"microvol-store"};
};

TEST_F(Store, CommittedSlicesComeBackWithTheirMetadataAndPixels) {
    auto store = SliceStore::open(dir_.path());
    ASSERT_TRUE(store) << store.error().message();
    const auto version = (*store)->schemaVersion();
    ASSERT_TRUE(version) << version.error().message();
    EXPECT_EQ(*version, SliceStore::kSchemaVersion);
    auto s = (*store)->createSession(session());
    ASSERT_TRUE(s);
    const struct {
        PixelFormat format;
        int bits;
    } cases[] = {{PixelFormat::Mono8, 8}, {PixelFormat::Mono16, 12}, {PixelFormat::RGB8, 8}};
    int index = 0;
    for (const auto& c : cases) {
        const Frame frame = frameFor(index, c.format, c.bits);
        auto record = (*store)->commitSlice(s->id, metadata(index, c.bits), frame);
        ASSERT_TRUE(record) << record.error().message();
        ++index;
    }
    store->reset();  // reopen: everything is on disk
    auto reopened = SliceStore::open(dir_.path());
    ASSERT_TRUE(reopened);
    auto slices = (*reopened)->slices(s->id);
    ASSERT_TRUE(slices);
    ASSERT_EQ(slices->size(), 3u);
    for (int i = 0; i < 3; ++i) {
        const auto& r = (*slices)[static_cast<std::size_t>(i)];
        const auto m = metadata(i, cases[i].bits);
        EXPECT_EQ(r.metadata.index, i);
        EXPECT_DOUBLE_EQ(r.metadata.thicknessUm, m.thicknessUm);
        EXPECT_EQ(r.metadata.captureTime, m.captureTime);
        EXPECT_EQ(r.metadata.cameraId, m.cameraId);
        EXPECT_EQ(r.metadata.bitDepth, cases[i].bits);
        EXPECT_EQ(r.metadata.sequence, m.sequence);
        auto pixels = (*reopened)->readSlicePixels(r);
        ASSERT_TRUE(pixels) << pixels.error().message();
        EXPECT_TRUE(samePixels(*pixels, frameFor(i, cases[i].format, cases[i].bits)));
        EXPECT_EQ(pixels->significantBits(), cases[i].bits);
    }
    // The metadata travels in the TIFF too.
    auto input = OIIO::ImageInput::open((*slices)[1].file.string());
    ASSERT_TRUE(input);
    const auto tags = nlohmann::json::parse(input->spec().get_string_attribute("ImageDescription"));
    EXPECT_DOUBLE_EQ(tags["thickness_um"].get<double>(), metadata(1).thicknessUm);
    EXPECT_EQ(tags["bit_depth"], 12);
}

// Purpose: the live volume's pairwise registrations are stored with a slice's result, come back
// for the processing parameters they were made with (after a reopen), not for others, and a
// pair recorded again is replaced. Example failure: links of another chain reused after the
// parameters changed.
TEST_F(Store, RegistrationsComeBackForTheirProcessingOnly) {
    auto store = SliceStore::open(dir_.path());
    ASSERT_TRUE(store) << store.error().message();
    auto s = (*store)->createSession(session());
    ASSERT_TRUE(s);
    std::vector<std::int64_t> ids;
    for (int index = 0; index < 3; ++index) {
        auto record = (*store)->commitSlice(s->id, metadata(index), frameFor(index));
        ASSERT_TRUE(record) << record.error().message();
        ids.push_back(record->id);
    }
    ProcessingParameters median;
    ProcessingParameters clahe;
    clahe.contrast = pipeline::ContrastMethod::Clahe;
    ProcessingResult result;
    result.toPreviousJson = R"({"matrix": [[1, 0, 2], [0, 1, 0]]})";
    result.provenance = "automatic";
    result.links = {{ids[2], ids[1], "first"}, {ids[2], ids[0], "second"}};
    result.linksProcessing = median;
    ASSERT_TRUE((*store)->recordProcessed(ids[2], "processed", result));
    result.links = {{ids[1], ids[0], "third"}};
    ASSERT_TRUE((*store)->recordProcessed(ids[1], "processed", result));
    result.links = {{ids[2], ids[0], "second again"}};
    ASSERT_TRUE((*store)->recordProcessed(ids[2], "processed", result));
    store->reset();

    auto reopened = SliceStore::open(dir_.path());
    ASSERT_TRUE(reopened);
    auto links = (*reopened)->registrations(s->id, median);
    ASSERT_TRUE(links) << links.error().message();
    std::map<std::pair<std::int64_t, std::int64_t>, std::string> found;
    for (const auto& link : *links) {
        found[{link.movingId, link.referenceId}] = link.transformJson;
    }
    const std::map<std::pair<std::int64_t, std::int64_t>, std::string> expected{
        {{ids[2], ids[1]}, "first"},
        {{ids[2], ids[0]}, "second again"},
        {{ids[1], ids[0]}, "third"}};
    EXPECT_EQ(found, expected);
    auto others = (*reopened)->registrations(s->id, clahe);
    ASSERT_TRUE(others);
    EXPECT_TRUE(others->empty()) << "links of another chain";
    auto otherSession = (*reopened)->registrations(s->id + 1, median);
    ASSERT_TRUE(otherSession);
    EXPECT_TRUE(otherSession->empty());
}

// Purpose: commits of one index racing each other leave exactly one slice, whose file holds the
// winner's pixels; nextIndex follows the highest index. Example failure: the loser's atomic
// rename replacing the committed file, then its refused insert deleting it.
TEST_F(Store, RacingCommitsOfOneIndexKeepTheWinnersFile) {
    auto store = SliceStore::open(dir_.path());
    ASSERT_TRUE(store);
    auto s = (*store)->createSession(session());
    ASSERT_TRUE(s);
    EXPECT_EQ(*(*store)->nextIndex(s->id), 0);
    constexpr int kRacers = 8;
    std::vector<int> won(kRacers, 0);
    std::vector<std::thread> racers;
    for (int r = 0; r < kRacers; ++r) {
        racers.emplace_back([&, r] {
            auto record = (*store)->commitSlice(s->id, metadata(5), frameFor(20 + r));
            won[static_cast<std::size_t>(r)] = record ? 1 : 0;
            if (!record) {
                EXPECT_EQ(record.error().code(), ErrorCode::AlreadyExists);
            }
        });
    }
    for (auto& racer : racers) {
        racer.join();
    }
    ASSERT_EQ(std::count(won.begin(), won.end(), 1), 1);
    const int winner = static_cast<int>(std::find(won.begin(), won.end(), 1) - won.begin());
    auto kept = (*store)->slices(s->id);
    ASSERT_TRUE(kept);
    ASSERT_EQ(kept->size(), 1u);
    ASSERT_TRUE(fs::exists(kept->front().file));
    EXPECT_TRUE(samePixels(*(*store)->readSlicePixels(kept->front()), frameFor(20 + winner)));
    EXPECT_EQ(*(*store)->nextIndex(s->id), 6);
}

// Purpose: a read never waits for a write: while another connection holds the catalog's write
// lock, a write waits inside the store and the store's reads still answer, with the last
// committed state; the write lands once the lock is free. Example failure: one connection behind
// one mutex, where the reads wait for the write (here up to the 5 s busy timeout, in the daemon
// a commit's sync) as a gRPC thread listing sessions would.
TEST_F(Store, ReadsAnswerWhileAWriteWaits) {
    auto store = SliceStore::open(dir_.path());
    ASSERT_TRUE(store);
    auto s = (*store)->createSession(session());
    ASSERT_TRUE(s);
    const int medianBefore = s->processing.medianSize;
    sqlite3* other = nullptr;
    ASSERT_EQ(sqlite3_open((dir_.path() / "catalog.sqlite").c_str(), &other), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(other, "BEGIN IMMEDIATE;", nullptr, nullptr, nullptr), SQLITE_OK);
    std::promise<void> started;
    auto write = std::async(std::launch::async, [&] {
        started.set_value();
        ProcessingParameters p = s->processing;
        p.medianSize = medianBefore == 5 ? 7 : 5;
        return (*store)->setProcessing(s->id, p);
    });
    started.get_future().wait();
    for (int k = 0; k < 200; ++k) {
        auto listed = (*store)->sessions();
        ASSERT_TRUE(listed);
        ASSERT_EQ(listed->size(), 1u);
        EXPECT_EQ(listed->front().processing.medianSize, medianBefore);  // the last commit's
        ASSERT_TRUE((*store)->slices(s->id));
    }
    // Still waiting for the lock: the reads above did not wait for it.
    EXPECT_EQ(write.wait_for(std::chrono::seconds(0)), std::future_status::timeout);
    ASSERT_EQ(sqlite3_exec(other, "COMMIT;", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(other);
    auto written = write.get();
    ASSERT_TRUE(written) << written.error().message();
    EXPECT_NE(written->processing.medianSize, medianBefore);
    EXPECT_EQ((*store)->session(s->id)->processing.medianSize, written->processing.medianSize);
}

TEST_F(Store, BadInputIsRefusedAndLeavesNothingBehind) {
    auto store = SliceStore::open(dir_.path());
    ASSERT_TRUE(store);
    auto s = (*store)->createSession(session());
    ASSERT_TRUE(s);
    auto m = metadata(12);
    m.thicknessUm = -3;
    auto bad = (*store)->commitSlice(s->id, m, frameFor(12));
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().message(), "slice 12: thickness must be > 0 µm, got -3");
    EXPECT_FALSE(fs::exists(dir_.path() / "sessions" / std::to_string(s->id) / "raw" / "0012.tif"));
    auto unknown = (*store)->commitSlice(999, metadata(1), frameFor(1));
    ASSERT_FALSE(unknown);
    EXPECT_EQ(unknown.error().code(), ErrorCode::NotFound);
    ASSERT_TRUE((*store)->commitSlice(s->id, metadata(2), frameFor(2)));
    auto twice = (*store)->commitSlice(s->id, metadata(2), frameFor(7));
    ASSERT_FALSE(twice);
    EXPECT_EQ(twice.error().code(), ErrorCode::AlreadyExists);
    auto kept = (*store)->slices(s->id);
    ASSERT_TRUE(kept);
    ASSERT_EQ(kept->size(), 1u);
    EXPECT_TRUE(
        samePixels(*(*store)->readSlicePixels(kept->front()), frameFor(2)));  // not overwritten
    auto tooDeep = (*store)->commitSlice(s->id, metadata(3, 16), frameFor(3, PixelFormat::Mono8));
    ASSERT_FALSE(tooDeep);
    EXPECT_NE(tooDeep.error().message().find("exceeds"), std::string::npos);
    auto badSession = session();
    badSession.defaultThicknessUm = 0;
    EXPECT_FALSE((*store)->createSession(badSession));
    auto huge = session();
    huge.specimen = std::string(30u << 20, 'x');  // once made `session list` fail for everyone
    auto refused = (*store)->createSession(huge);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().message(),
              "session: specimen must be at most 4096 bytes, got 31457280");
}

TEST_F(Store, ForeignOrNewerCatalogsAreRefused) {
    {
        auto store = SliceStore::open(dir_.path());
        ASSERT_TRUE(store);
    }
    // The catalog opened with its schema version set to `version`, by SQLite itself.
    const auto openAtVersion = [&](int version) {
        sqlite3* db = nullptr;
        EXPECT_EQ(sqlite3_open((dir_.path() / "catalog.sqlite").c_str(), &db), SQLITE_OK);
        sqlite3_exec(db, ("PRAGMA user_version = " + std::to_string(version) + ";").c_str(),
                     nullptr, nullptr, nullptr);
        sqlite3_close(db);
        return SliceStore::open(dir_.path());
    };
    auto newer = openAtVersion(99);
    ASSERT_FALSE(newer);
    EXPECT_EQ(newer.error().code(), ErrorCode::DataLoss);
    EXPECT_NE(newer.error().message().find("newer"), std::string::npos);
    // A negative version is no migration's start (it indexed before the migrations once).
    auto negative = openAtVersion(-1);
    ASSERT_FALSE(negative);
    EXPECT_EQ(negative.error().code(), ErrorCode::DataLoss);
    EXPECT_NE(negative.error().message().find("schema version -1"), std::string::npos)
        << negative.error().message();

    testing::ScratchDir other{"microvol-store-junk"};
    std::ofstream(other.path() / "catalog.sqlite")
        << "this is not a database, just some bytes.............";
    auto junk = SliceStore::open(other.path());
    ASSERT_FALSE(junk);
}

// A writer is killed with SIGKILL while committing; after reopening, every slice it reported as
// committed is there and reads back exactly, no row points at a missing file, and no temporary
// file is left. The child reports each commit through a pipe: the kill lands at a point the
// parent chose by count, while the child is busy with the next slice.
TEST_F(Store, SigkillDuringCaptureNeverLosesACommittedSlice) {
    std::int64_t sessionId = 0;
    {
        auto store = SliceStore::open(dir_.path());
        ASSERT_TRUE(store);
        sessionId = (*store)->createSession(session())->id;
    }
    int next = 0;
    for (int killAfter : {1, 4, 9}) {
        int fds[2];
        ASSERT_EQ(::pipe(fds), 0);
        const pid_t child = ::fork();
        if (child == 0) {
            ::close(fds[0]);
            auto store = SliceStore::open(dir_.path());
            for (int i = next; store; ++i) {
                if ((*store)->commitSlice(sessionId, metadata(i), frameFor(i))) {
                    const int acknowledged = i;
                    if (::write(fds[1], &acknowledged, sizeof acknowledged) !=
                        sizeof acknowledged) {
                        break;
                    }
                }
            }
            ::_exit(0);
        }
        ::close(fds[1]);
        int acknowledged = -1;
        int count = 0;
        while (count < killAfter &&
               ::read(fds[0], &acknowledged, sizeof acknowledged) == sizeof acknowledged) {
            ++count;
        }
        ::kill(child, SIGKILL);
        ::waitpid(child, nullptr, 0);
        // Acknowledgements already in the pipe are commits too.
        while (::read(fds[0], &acknowledged, sizeof acknowledged) == sizeof acknowledged) {
        }
        ::close(fds[0]);
        ASSERT_GE(acknowledged, next) << "the child committed nothing";

        auto store = SliceStore::open(dir_.path());
        ASSERT_TRUE(store) << store.error().message();
        auto slices = (*store)->slices(sessionId);
        ASSERT_TRUE(slices);
        ASSERT_GE(static_cast<int>(slices->size()), acknowledged + 1);
        for (const auto& r : *slices) {
            auto pixels = (*store)->readSlicePixels(r);
            ASSERT_TRUE(pixels) << "slice " << r.metadata.index << ": " << pixels.error().message();
            EXPECT_TRUE(samePixels(*pixels, frameFor(r.metadata.index)))
                << "slice " << r.metadata.index;
            EXPECT_EQ(r.metadata.index, &r - &slices->front());  // contiguous: nothing half-made
        }
        for (const auto& entry : fs::recursive_directory_iterator(dir_.path() / "sessions")) {
            EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos)
                << entry.path();
        }
        next = static_cast<int>(slices->size());
    }
}

}  // namespace
}  // namespace microvol::daemon
