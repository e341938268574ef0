// SliceSpill: slices set aside on disk come back as they went in, in any order, and leave
// nothing behind in the directory.

#include "pipeline/volume/slice_spill.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"
#include "tests/support/scratch.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

cv::Mat random(int rows, int cols, int type, std::uint64_t seed) {
    cv::Mat m(rows, cols, type);
    cv::RNG rng(seed);
    rng.fill(m, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
    return m;
}

// Purpose: each slice taken back equals the one put, whatever its format (8-bit with nuclei and
// zones, 16-bit without labels, RGB given as a view into a larger image), in another order than
// put; a slice put twice, or taken when not held, is refused; the directory stays empty (an
// unnamed file) and the bytes held go back to 0. Example failure: planes read from another
// slice's offset, a view written with the parent's stride, or a named file left behind.
TEST(SliceSpill, SlicesComeBackAsTheyWentIn) {
    testing::ScratchDir dir("microvol-spill");
    auto spill = SliceSpill::create(dir.path());
    ASSERT_TRUE(spill) << spill.error().message();

    const cv::Mat wide = random(40, 50, CV_8UC3, 3);
    std::vector<StackSlice> slices(3);
    slices[0].image = random(30, 20, CV_8UC1, 1);
    slices[0].nuclei = random(30, 20, CV_8UC1, 11);
    slices[0].zones = random(30, 20, CV_8UC1, 12);
    slices[1].image = random(30, 20, CV_16UC1, 2);
    slices[2].image = wide(cv::Rect(7, 5, 20, 30));  // not continuous
    slices[2].nuclei = random(30, 20, CV_8UC1, 31);
    ASSERT_FALSE(slices[2].image.isContinuous());
    std::uint64_t bytes = 0;
    for (std::size_t k = 0; k < slices.size(); ++k) {
        ASSERT_TRUE(spill->put(k, slices[k]));
        for (const cv::Mat* m : {&slices[k].image, &slices[k].nuclei, &slices[k].zones}) {
            bytes += m->total() * m->elemSize();
        }
        EXPECT_EQ(spill->bytesHeld(), bytes);
    }
    EXPECT_TRUE(fs::is_empty(dir.path()));
    const auto twice = spill->put(1, slices[1]);
    ASSERT_FALSE(twice);
    EXPECT_EQ(twice.error().code(), ErrorCode::AlreadyExists);
    EXPECT_NE(twice.error().message().find("slice 1"), std::string::npos);

    for (const std::size_t k : {2u, 0u, 1u}) {
        ASSERT_TRUE(spill->holds(k));
        auto back = spill->take(k);
        ASSERT_TRUE(back) << back.error().message();
        EXPECT_FALSE(spill->holds(k));
        const std::string what = "slice " + std::to_string(k);
        EXPECT_TRUE(testing::sameImage(back->image, slices[k].image)) << what + " image";
        EXPECT_EQ(back->nuclei.empty(), slices[k].nuclei.empty()) << what;
        EXPECT_EQ(back->zones.empty(), slices[k].zones.empty()) << what;
        if (!slices[k].nuclei.empty()) {
            EXPECT_TRUE(testing::sameImage(back->nuclei, slices[k].nuclei)) << what + " nuclei";
        }
        if (!slices[k].zones.empty()) {
            EXPECT_TRUE(testing::sameImage(back->zones, slices[k].zones)) << what + " zones";
        }
    }
    EXPECT_EQ(spill->bytesHeld(), 0u);
    const auto gone = spill->take(1);
    ASSERT_FALSE(gone);
    EXPECT_EQ(gone.error().code(), ErrorCode::NotFound);
    // Emptied, it starts again: a slice put now comes back too.
    ASSERT_TRUE(spill->put(7, slices[0]));
    auto again = spill->take(7);
    ASSERT_TRUE(again) << again.error().message();
    EXPECT_TRUE(testing::sameImage(again->zones, slices[0].zones)) << "slice 7 zones";
    EXPECT_TRUE(fs::is_empty(dir.path()));
}

// Purpose: a slice that cannot be set aside whole (the disk refuses its second plane: here a file
// size limit, as a full disk would) is refused with the reason, and the spill is as it was: the
// slices held before come back, nothing of the refused one counts, and a later put works.
// Example failure: the first plane left counted, or the next slice written after the hole.
TEST(SliceSpill, AFailedPutLeavesTheSpillAsItWas) {
    testing::ScratchDir dir("microvol-spill");
    auto spill = SliceSpill::create(dir.path());
    ASSERT_TRUE(spill) << spill.error().message();
    const StackSlice small{random(64, 64, CV_8UC1, 5), {}, {}, 0, {}};
    ASSERT_TRUE(spill->put(0, small));
    const std::uint64_t held = spill->bytesHeld();
    const StackSlice big{random(512, 512, CV_8UC1, 6), random(512, 512, CV_8UC1, 7), {}, 0, {}};

    // Writes past 400 kB fail with EFBIG (SIGXFSZ ignored, as a daemon would not be killed).
    rlimit saved{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
    const auto previousHandler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit limited = saved;
    limited.rlim_cur = 400'000;
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limited), 0);
    const auto refused = spill->put(1, big);
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &saved), 0);
    std::signal(SIGXFSZ, previousHandler);

    ASSERT_FALSE(refused);
    EXPECT_NE(refused.error().message().find("slice 1"), std::string::npos)
        << refused.error().message();
    EXPECT_NE(refused.error().message().find("cannot set a slice aside"), std::string::npos)
        << refused.error().message();
    EXPECT_FALSE(spill->holds(1));
    EXPECT_EQ(spill->bytesHeld(), held);
    ASSERT_TRUE(spill->put(2, big));
    auto two = spill->take(2);
    ASSERT_TRUE(two) << two.error().message();
    EXPECT_TRUE(testing::sameImage(two->nuclei, big.nuclei));
    auto zero = spill->take(0);
    ASSERT_TRUE(zero) << zero.error().message();
    EXPECT_TRUE(testing::sameImage(zero->image, small.image));
}

// Whether the file system of `directory` frees a range punched out of a file.
bool punchesHoles(const fs::path& directory) {
    const int fd = ::open(directory.c_str(), O_TMPFILE | O_RDWR, 0600);
    if (fd < 0) {
        return false;
    }
    const bool ok = ::ftruncate(fd, 1 << 20) == 0 &&
                    ::fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, 0, 4096) == 0;
    ::close(fd);
    return ok;
}

// Purpose: a slice taken gives its space on disk back at once, not when the spill ends: with
// four slices held and three taken, the file takes about one slice's bytes (plus a block at each
// end of each plane), not four. That bounds what a build needs on disk while it drains the spill
// into the volume. Example failure: the hole punch left out or given the wrong range.
TEST(SliceSpill, ASliceTakenGivesItsSpaceBack) {
    testing::ScratchDir dir("microvol-spill");
    if (!punchesHoles(dir.path())) {
        GTEST_SKIP() << dir.path() << ": this file system does not punch holes in files";
    }
    auto spill = SliceSpill::create(dir.path());
    ASSERT_TRUE(spill) << spill.error().message();
    std::uint64_t sliceBytes = 0;
    for (std::size_t k = 0; k < 4; ++k) {
        const StackSlice slice{
            random(301, 257, CV_8UC3, 20 + k), random(301, 257, CV_8UC1, 30 + k), {}, 0, {}};
        ASSERT_TRUE(spill->put(k, slice));
        sliceBytes = spill->bytesHeld() / (k + 1);
    }
    ASSERT_GE(spill->bytesOnDisk(), 4 * sliceBytes);  // written, not sparse
    for (std::size_t k : {2, 0, 3}) {
        ASSERT_TRUE(spill->take(k));
    }
    EXPECT_EQ(spill->bytesHeld(), sliceBytes);
    constexpr std::uint64_t kBlockSlack = 2 * 2 * 4096;  // two planes a slice, a block each end
    EXPECT_LE(spill->bytesOnDisk(), sliceBytes + 3 * kBlockSlack) << "of " << 4 * sliceBytes;
    auto one = spill->take(1);
    ASSERT_TRUE(one) << one.error().message();
    EXPECT_TRUE(testing::sameImage(one->image, random(301, 257, CV_8UC3, 21)));
    EXPECT_EQ(spill->bytesOnDisk(), 0u);  // empty: truncated
}

TEST(SliceSpill, AMissingDirectoryIsNamed) {
    testing::ScratchDir dir("microvol-spill");
    const fs::path missing = dir.path() / "absent";
    auto spill = SliceSpill::create(missing);
    ASSERT_FALSE(spill);
    EXPECT_EQ(spill.error().code(), ErrorCode::Io);
    EXPECT_NE(spill.error().message().find(missing.string()), std::string::npos)
        << spill.error().message();
}

}  // namespace
}  // namespace microvol::pipeline
