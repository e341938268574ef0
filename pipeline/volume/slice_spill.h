#pragma once

// Slices set aside on disk while they wait to be placed: `microvol build` with a reference slice
// later in the series (the default, the middle one) cannot place a slice until the reference's
// transform has settled, and without a spill would hold every slice before it in memory. A spill
// is one unnamed file in a directory of the caller's choice (O_TMPFILE; where the file system
// has none, a file unlinked as soon as it is made), so the space goes back to the file system
// however the process ends, and nothing is left behind to clean up. The slices are raw, written
// and read back whole; their space is given back as each is taken.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>

#include "pipeline/core/error.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::pipeline {

class SliceSpill {
  public:
    // A spill in `directory` (which must exist and be writable: the error names it).
    static Result<SliceSpill> create(const std::filesystem::path& directory);
    SliceSpill(SliceSpill&& other) noexcept;
    SliceSpill& operator=(SliceSpill&& other) noexcept;
    SliceSpill(const SliceSpill&) = delete;
    SliceSpill& operator=(const SliceSpill&) = delete;
    ~SliceSpill();

    // Sets aside slice `key`'s image, nuclei mask and zone labels (its thickness and transform
    // are not kept). A key already held is refused. Errors: the disk's (NoSpace when full).
    Status put(std::size_t key, const StackSlice& slice);
    bool holds(std::size_t key) const { return index_.count(key) != 0; }
    // Slice `key` as put (thickness 0, identity transform), forgotten by the spill. NotFound for
    // a key not held; DataLoss where the file gives back less than was written.
    Result<StackSlice> take(std::size_t key);
    // Bytes of the slices held now.
    std::uint64_t bytesHeld() const { return bytesHeld_; }
    // Bytes the file takes on disk now (its allocated blocks): about bytesHeld() where the file
    // system punches holes, as a slice taken gives its space back; else the most held so far.
    std::uint64_t bytesOnDisk() const;

  private:
    // Where one plane lies in the file; rows 0: none (an absent label plane).
    struct Plane {
        std::uint64_t offset = 0;
        int rows = 0;
        int cols = 0;
        int type = 0;
    };
    struct Entry {
        Plane image;
        Plane nuclei;
        Plane zones;
    };
    SliceSpill(int fd, std::filesystem::path directory);
    Result<Plane> write(const cv::Mat& plane);
    Result<cv::Mat> read(const Plane& plane) const;
    void giveBack(const Plane& plane);

    int fd_ = -1;
    std::filesystem::path directory_;  // for messages
    std::uint64_t end_ = 0;            // the file's length: the next plane goes here
    std::uint64_t bytesHeld_ = 0;
    std::map<std::size_t, Entry> index_;
};

}  // namespace microvol::pipeline
