// The live volume within its memory budget (issue 18, daemon/session/live_stack.h): a stack
// that outgrows the budget goes down resolution levels, keeps every section, covers the same
// specimen, shares one budget with the other sessions' stacks, and refuses a slice only when
// even the coarsest level does not fit. Sections: a synthetic series of 640×512 (tissue
// ellipsoid with nuclei; tests/tools/synthetic_volume.h), cycled for long series.

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include <opencv2/imgproc.hpp>

#include "daemon/session/live_stack.h"
#include "pipeline/core/limits.h"
#include "tests/support/sanitizers.h"
#include "tests/tools/synthetic_volume.h"

namespace microvol {
namespace {

using daemon::LiveStack;
using daemon::MemoryLease;
using daemon::PlacedSlice;
using daemon::VolumeMemory;

constexpr double kPixelUm = 0.5;
constexpr double kThicknessUm = 5.0;

const pipeline::Volume& sections() {
    static const pipeline::Volume v = [] {
        testing::SyntheticVolumeOptions o;
        o.width = 640;
        o.height = 512;
        o.depth = 44;
        o.pixelSizeUm = kPixelUm;
        o.thicknessUm = kThicknessUm;
        o.seed = 7;
        return testing::makeSyntheticVolume(o);
    }();
    return v;
}

PlacedSlice section(std::size_t z) {
    return {sections().slice(static_cast<int>(z % static_cast<std::size_t>(sections().depth()))),
            {},
            {}};
}

// The level a stack of `slices` 8-bit 640×512 sections takes within `budget` bytes, counted
// here independently of LiveStack: the finest whose halved planes fit.
int expectedLevel(std::uint64_t slices, std::uint64_t budget) {
    cv::Size size(640, 512);
    for (int level = 0; level <= kMaxVolumeLevel; ++level) {
        if (static_cast<std::uint64_t>(size.area()) * slices <= budget) {
            return level;
        }
        size = {(size.width + 1) / 2, (size.height + 1) / 2};
    }
    return -1;
}

void fill(LiveStack& stack, std::size_t slices) {
    for (std::size_t z = 0; z < slices; ++z) {
        ASSERT_TRUE(stack.append(section(z), kThicknessUm, 1)) << "slice " << z;
    }
}

// This process's memory from /proc/self/status (VmRSS, VmHWM), KiB.
long statusKb(const std::string& key) {
    std::ifstream status("/proc/self/status");
    for (std::string line; std::getline(status, line);) {
        if (line.rfind(key + ":", 0) == 0) {
            return std::stol(line.substr(key.size() + 1));
        }
    }
    return -1;
}

// The daemon's default render of a snapshot, with `classifier`'s tissue levels.
cv::Mat renderOf(const daemon::VolumeSnapshot& snapshot, const pipeline::TissueLevels& tissue) {
    pipeline::RenderParams p;
    p.width = 256;
    p.height = 256;
    p.camera.azimuthDeg = 30;
    p.camera.elevationDeg = 20;
    p.classifier = pipeline::fittedClassifier(pipeline::ClassifierKind::Density, tissue);
    auto image = snapshot.renderer->render(p);
    EXPECT_TRUE(image) << image.error().message();
    return image ? *image : cv::Mat();
}

cv::Mat coverage(const cv::Mat& rgba) {
    std::vector<cv::Mat> channels;
    cv::split(rgba, channels);
    return channels[3] > 32;
}

// Purpose: the levels a growing stack takes are the finest that fit, every section stays, and a
// reduced plane is the mean of each 2×2 of the one above, with the specimen's extent unchanged.
// Example failure: a stack that keeps growing past its budget, or a level whose spacing was not
// scaled (a volume a quarter of the specimen's size).
TEST(LiveStack, AStackOverItsBudgetGoesDownALevelKeepingEverySection) {
    constexpr std::uint64_t kBudget = 2u << 20;
    VolumeMemory memory(kBudget);
    LiveStack stack(&memory);
    constexpr std::size_t kSlices = 40;
    for (std::size_t z = 0; z < kSlices; ++z) {
        ASSERT_TRUE(stack.append(section(z), kThicknessUm, 1));
        EXPECT_EQ(stack.level(), expectedLevel(z + 1, kBudget)) << "after slice " << z;
        EXPECT_LE(memory.used(), kBudget);
    }
    ASSERT_EQ(stack.level(), 2) << "the test must cross two levels";
    EXPECT_EQ(stack.canvas(), cv::Size(640, 512)) << "slices are placed at full resolution";
    auto snapshot = stack.snapshot(1, 0, kPixelUm, nullptr);
    ASSERT_TRUE(snapshot) << snapshot.error().message();
    const pipeline::Volume& v = *(*snapshot)->volume;
    EXPECT_EQ((*snapshot)->level, 2);
    EXPECT_EQ(v.depth(), static_cast<int>(kSlices));
    EXPECT_EQ(v.width(), 160);
    EXPECT_EQ(v.height(), 128);
    EXPECT_DOUBLE_EQ(v.width() * v.spacingXUm(), 640 * kPixelUm);
    EXPECT_DOUBLE_EQ(v.height() * v.spacingYUm(), 512 * kPixelUm);
    EXPECT_EQ(v.thicknessesUm(), std::vector<double>(kSlices, kThicknessUm));
    EXPECT_EQ(v.memoryBytes(), memory.used());
    // Level 2 is the mean of each 4×4 of the section (two halvings, each rounded).
    for (const int z : {0, 13, 39}) {
        const cv::Mat full = section(static_cast<std::size_t>(z)).image;
        double worst = 0;
        for (int y = 0; y < v.height(); ++y) {
            for (int x = 0; x < v.width(); ++x) {
                const double mean = cv::mean(full(cv::Rect(4 * x, 4 * y, 4, 4)))[0];
                worst = std::max(worst, std::abs(mean - v.slice(z).at<std::uint8_t>(y, x)));
            }
        }
        EXPECT_LE(worst, 1.0) << "slice " << z;
    }
}

// Purpose: the volume's gray levels (what the default classifier is fitted to) follow the slices
// the solve re-places and a level change, counted once per snapshot: they equal the levels of
// the published volume counted from scratch. Example failure: a replaced slice's old histogram
// left in the sum.
TEST(LiveStack, TheGrayLevelsFollowReplacedSlicesAndLevels) {
    VolumeMemory memory(2u << 20);
    LiveStack stack(&memory);
    const auto check = [&](std::uint64_t version) {
        auto snapshot = stack.snapshot(version, 0, kPixelUm, nullptr);
        ASSERT_TRUE(snapshot);
        const auto counted = pipeline::tissueLevels(pipeline::grayHistogram(*(*snapshot)->volume));
        ASSERT_TRUE(counted);
        ASSERT_TRUE((*snapshot)->tissue);
        EXPECT_DOUBLE_EQ((*snapshot)->tissue->median, counted->median) << "version " << version;
        EXPECT_DOUBLE_EQ((*snapshot)->tissue->glass, counted->glass);
        EXPECT_DOUBLE_EQ((*snapshot)->tissue->tissueFraction, counted->tissueFraction);
    };
    fill(stack, 5);
    check(1);
    // Glass (a blank section) in place of slices 1-3, slice 2 twice before the next snapshot.
    const cv::Mat blank(512, 640, CV_8UC1, cv::Scalar(235));
    for (const std::size_t z : {1u, 2u, 2u, 3u}) {
        stack.replace(z, {blank, {}, {}}, 2);
    }
    check(2);
    fill(stack, 10);  // 15 in all: level 2 within 2 MiB
    ASSERT_GT(stack.level(), 0);
    check(3);
}

// Purpose: a level's planes do not depend on when the stack reached it: two budgets that change
// level at other slices give the same volume (a restart gives back the volume clients saw).
// Example failure: slices that arrive at level 2 reduced in one step while older ones were
// halved twice.
TEST(LiveStack, ALevelReachedAtOtherSlicesHoldsTheSamePlanes) {
    VolumeMemory wide(2u << 20);
    VolumeMemory narrow(1u << 20);
    LiveStack a(&wide);
    LiveStack b(&narrow);
    fill(a, 40);
    fill(b, 40);
    ASSERT_EQ(a.level(), 2);
    ASSERT_EQ(b.level(), 2);
    const auto va = (*a.snapshot(1, 0, kPixelUm, nullptr))->volume;
    const auto vb = (*b.snapshot(1, 0, kPixelUm, nullptr))->volume;
    for (int z = 0; z < 40; ++z) {
        EXPECT_EQ(cv::norm(va->slice(z), vb->slice(z), cv::NORM_INF), 0.0) << "slice " << z;
    }
}

// Purpose: every session's stack takes its share of one budget; the one that grows goes down,
// and a stack that ends gives its share back. Example failure: a budget per session, so that
// ten sessions hold ten budgets.
TEST(LiveStack, StacksShareOneBudget) {
    constexpr std::uint64_t kBudget = 2u << 20;
    VolumeMemory memory(kBudget);
    LiveStack second(&memory);
    {
        LiveStack first(&memory);
        fill(first, 6);  // 6 × 320 KiB: full resolution
        ASSERT_EQ(first.level(), 0);
        fill(second, 1);  // what is left does not hold a full-resolution section
        EXPECT_EQ(second.level(), 1);
        EXPECT_EQ(memory.used(), first.bytes() + second.bytes());
        EXPECT_LE(memory.used(), kBudget);
    }
    EXPECT_EQ(memory.used(), second.bytes());
    LiveStack third(&memory);
    fill(third, 6);
    EXPECT_EQ(third.level(), 0) << "the first stack's share came back";
}

// Purpose: a stack that does not fit even at the coarsest level takes no more slices, says why
// and how to change it, and keeps what it has. Example failure: memory growing past the budget
// once the levels run out, or a half-appended slice.
TEST(LiveStack, AStackThatDoesNotFitAtTheCoarsestLevelRefusesTheSlice) {
    // 640×512 at 1/32 is 20×16 = 320 bytes a section.
    constexpr std::uint64_t kBudget = 12 * 320;
    VolumeMemory memory(kBudget);
    LiveStack stack(&memory);
    fill(stack, 12);
    EXPECT_EQ(stack.level(), kMaxVolumeLevel);
    const auto refused = stack.append(section(12), kThicknessUm, 1);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code(), ErrorCode::ResourceExhausted);
    for (const char* part : {"13 slices", "1/32", "volume_memory_mbytes"}) {
        EXPECT_NE(refused.error().message().find(part), std::string::npos)
            << part << " in: " << refused.error().message();
    }
    EXPECT_EQ(stack.size(), 12u);
    EXPECT_EQ(memory.used(), kBudget);
    auto snapshot = stack.snapshot(1, 0, kPixelUm, nullptr);
    ASSERT_TRUE(snapshot);
    EXPECT_EQ((*snapshot)->volume->depth(), 12);
}

// Purpose: a reduced level renders the same specimen as full resolution: the tissue covers the
// same pixels of the image. Example failure: a reduced volume drawn at a quarter of its size, or
// shifted by half a coarse pixel.
TEST(LiveStack, AReducedLevelRendersTheSameSpecimen) {
    LiveStack full;
    VolumeMemory memory(2u << 20);
    LiveStack reduced(&memory);
    fill(full, 44);
    fill(reduced, 44);
    ASSERT_EQ(reduced.level(), 2);
    const auto fullSnapshot = *full.snapshot(1, 0, kPixelUm, nullptr);
    const auto reducedSnapshot = *reduced.snapshot(1, 0, kPixelUm, nullptr);
    ASSERT_TRUE(fullSnapshot->tissue);
    const cv::Mat a = coverage(renderOf(*fullSnapshot, *fullSnapshot->tissue));
    const cv::Mat b = coverage(renderOf(*reducedSnapshot, *fullSnapshot->tissue));
    ASSERT_FALSE(a.empty());
    ASSERT_FALSE(b.empty());
    const double both = cv::countNonZero(a & b);
    const double either = cv::countNonZero(a | b);
    ASSERT_GT(either, 0.1 * static_cast<double>(a.total())) << "the tissue is in view";
    EXPECT_GT(both / either, 0.9) << "intersection over union of the tissue's pixels";
}

// Purpose: the long series — 5,000 sections stay within the budget (what the stack
// accounts and what the process holds) and render from a reduced level. Example failure: the
// 6.5 GB of a series at full resolution, or planes of the finer levels never freed.
TEST(LiveStack, AFiveThousandSectionSeriesStaysWithinItsBudgetAndRendersReduced) {
    constexpr std::uint64_t kBudget = 128u << 20;
    constexpr std::size_t kSlices = 5000;
    (void)sections();  // the source planes, before the baseline
    const long before = statusKb("VmRSS");
    ASSERT_GT(before, 0) << "/proc/self/status has no VmRSS";
    VolumeMemory memory(kBudget);
    LiveStack stack(&memory);
    fill(stack, kSlices);
    ASSERT_EQ(stack.size(), kSlices);
    EXPECT_EQ(stack.level(), expectedLevel(kSlices, kBudget));
    EXPECT_EQ(stack.level(), 2);
    EXPECT_LE(memory.used(), kBudget);
    auto snapshot = stack.snapshot(1, 0, kPixelUm, nullptr);
    ASSERT_TRUE(snapshot) << snapshot.error().message();
    ASSERT_TRUE((*snapshot)->tissue);
    const cv::Mat image = renderOf(**snapshot, *(*snapshot)->tissue);
    ASSERT_FALSE(image.empty());
    EXPECT_GT(cv::countNonZero(coverage(image)), 0.1 * static_cast<double>(image.total()))
        << "tissue in the render";
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
    // The process: the budget, plus the renderer's block structures and per-slice bookkeeping
    // (histograms, 2 KiB a slice) — 48 MiB is far below one more level's 410 MiB.
    const long after = statusKb("VmRSS");
    EXPECT_LE(after - before, static_cast<long>(kBudget >> 10) + (48 << 10))
        << "resident growth, KiB (budget " << (kBudget >> 10) << " KiB)";
}

}  // namespace
}  // namespace microvol
