#include "daemon/session/plane_cache.h"

#include <xxhash.h>

#include <array>
#include <charconv>
#include <cstring>
#include <fstream>
#include <memory>
#include <set>
#include <string_view>
#include <system_error>

#include <fmt/format.h>

#include "pipeline/core/logging.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::daemon {

namespace {

constexpr std::array<char, 8> kMagic{'M', 'V', 'P', 'L', 'A', 'N', 'E', 'S'};
constexpr std::uint32_t kFormat = 1;
// No plane is larger than the volume's limits allow; a header claiming more is damage.
constexpr std::uint64_t kMaxPlaneBytes = std::uint64_t{1} << 32;
constexpr std::uint32_t kMaxText = 1u << 20;

// The file's bytes, appended to and checksummed as they go.
class Writer {
  public:
    void bytes(const void* data, std::size_t size) {
        out_.append(static_cast<const char*>(data), size);
    }
    template <typename T>
    void value(T v) {
        bytes(&v, sizeof v);
    }
    void text(const std::string& s) {
        value(static_cast<std::uint32_t>(s.size()));
        bytes(s.data(), s.size());
    }
    void plane(const cv::Mat& m) {
        const cv::Mat c = m.isContinuous() ? m : m.clone();
        value(static_cast<std::int32_t>(c.rows));
        value(static_cast<std::int32_t>(c.cols));
        value(static_cast<std::int32_t>(c.empty() ? 0 : c.type()));
        bytes(c.data, c.total() * c.elemSize());
    }
    std::string finish() {
        value(static_cast<std::uint64_t>(XXH3_64bits(out_.data(), out_.size())));
        return std::move(out_);
    }

  private:
    std::string out_;
};

// Reads the file in order, checksumming what it reads; any short read or implausible size makes
// it fail (and the entry is then ignored).
class Reader {
  public:
    explicit Reader(const std::filesystem::path& file) : in_(file, std::ios::binary) {
        XXH3_64bits_reset(state_.get());
    }
    bool ok() const { return ok_ && static_cast<bool>(in_); }
    void bytes(void* data, std::size_t size) {
        if (!ok_ || size == 0) {
            return;
        }
        in_.read(static_cast<char*>(data), static_cast<std::streamsize>(size));
        if (!in_) {
            ok_ = false;
            return;
        }
        XXH3_64bits_update(state_.get(), data, size);
    }
    template <typename T>
    T value() {
        T v{};
        bytes(&v, sizeof v);
        return v;
    }
    std::string text() {
        const auto size = value<std::uint32_t>();
        if (size > kMaxText) {
            ok_ = false;
            return {};
        }
        std::string s(size, '\0');
        bytes(s.data(), size);
        return s;
    }
    cv::Mat plane() {
        const auto rows = value<std::int32_t>();
        const auto cols = value<std::int32_t>();
        const auto type = value<std::int32_t>();
        if (!ok_ || rows == 0) {
            return {};
        }
        const bool known = type == CV_8UC1 || type == CV_16UC1 || type == CV_8UC3;
        if (!known || rows < 0 || cols <= 0 ||
            std::uint64_t(rows) * std::uint64_t(cols) * 6 > kMaxPlaneBytes) {
            ok_ = false;
            return {};
        }
        cv::Mat m(rows, cols, type);
        bytes(m.data, m.total() * m.elemSize());
        return m;
    }
    // Whether the stored checksum matches what was read, and nothing follows it.
    bool checksumMatches() {
        const auto computed = static_cast<std::uint64_t>(XXH3_64bits_digest(state_.get()));
        std::uint64_t stored = 0;
        in_.read(reinterpret_cast<char*>(&stored), sizeof stored);
        return ok() && stored == computed && in_.peek() == std::char_traits<char>::eof();
    }

  private:
    std::ifstream in_;
    bool ok_ = true;
    std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> state_{XXH3_createState(),
                                                                    &XXH3_freeState};
};

}  // namespace

std::filesystem::path PlaneCache::fileOf(std::int64_t sliceId) const {
    return dir_ / fmt::format("{}.planes", sliceId);
}

std::optional<PlaneCache::Entry> PlaneCache::read(std::int64_t sliceId,
                                                  const std::string& key) const {
    if (!enabled()) {
        return std::nullopt;
    }
    Reader in(fileOf(sliceId));
    std::array<char, 8> magic{};
    in.bytes(magic.data(), magic.size());
    if (!in.ok() || magic != kMagic || in.value<std::uint32_t>() != kFormat || in.text() != key) {
        return std::nullopt;  // none, another format, or made under another key
    }
    Entry entry;
    entry.toFirstJson = in.text();
    entry.planes.image = in.plane();
    entry.planes.nuclei = in.plane();
    entry.planes.zones = in.plane();
    if (!in.checksumMatches() || entry.planes.image.empty()) {
        log::get("processing")
            ->warn("placed planes of slice {} damaged ({}): made again", sliceId,
                   fileOf(sliceId).string());
        return std::nullopt;
    }
    return entry;
}

void PlaneCache::removeAllBut(const std::vector<std::int64_t>& kept) const {
    if (!enabled()) {
        return;
    }
    const std::set<std::int64_t> keep(kept.begin(), kept.end());
    std::error_code ec;
    for (const auto& file : std::filesystem::directory_iterator(dir_, ec)) {
        // "<slice id>.planes"; anything else (a temporary file a write left) is not ours to judge.
        const std::string name = file.path().filename().string();
        std::int64_t id = 0;
        const auto [end, error] = std::from_chars(name.data(), name.data() + name.size(), id);
        if (error == std::errc{} && std::string_view(end) == ".planes" && !keep.contains(id)) {
            std::error_code removed;
            std::filesystem::remove(file.path(), removed);
        }
    }
}

void PlaneCache::write(std::int64_t sliceId, const std::string& key, const Entry& entry) const {
    if (!enabled()) {
        return;
    }
    std::error_code ec;
    std::filesystem::create_directories(dir_, ec);
    const auto space = std::filesystem::space(dir_, ec);
    if (ec || space.available < kPlaneCacheFreeSpace) {
        return;  // the room is the captures': derived data waits for a roomier disk
    }
    Writer out;
    out.bytes(kMagic.data(), kMagic.size());
    out.value(kFormat);
    out.text(key);
    out.text(entry.toFirstJson);
    out.plane(entry.planes.image);
    out.plane(entry.planes.nuclei);
    out.plane(entry.planes.zones);
    if (auto ok = pipeline::writeFileUnsynced(fileOf(sliceId), out.finish()); !ok) {
        log::get("processing")
            ->warn("placed planes of slice {} not kept ({}): a restart makes them again", sliceId,
                   ok.error().message());
    }
}

}  // namespace microvol::daemon
