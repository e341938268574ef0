#include "pipeline/export/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kSourceNames{std::array<std::pair<MeshSource, std::string_view>, 3>{{
    {MeshSource::Density, "density"},
    {MeshSource::Labels, "labels"},
    {MeshSource::Zones, "zones"},
}}};

// The label channel a mesh source reads; nullopt for the density.
std::optional<LabelChannel> channelOf(MeshSource source) {
    switch (source) {
        case MeshSource::Labels:
            return LabelChannel::Nuclei;
        case MeshSource::Zones:
            return LabelChannel::Zones;
        case MeshSource::Density:
            break;
    }
    return std::nullopt;
}
constexpr EnumNames kInsideNames{std::array<std::pair<MeshInside, std::string_view>, 2>{{
    {MeshInside::Below, "below"},
    {MeshInside::Above, "above"},
}}};
constexpr EnumNames kFormatNames{std::array<std::pair<MeshFormat, std::string_view>, 2>{{
    {MeshFormat::Ply, "ply"},
    {MeshFormat::Stl, "stl"},
}}};

// The six tetrahedra of a cube around its diagonal from corner 0 to corner 7 (corner bits: 1 = +x,
// 2 = +y, 4 = +z): one per order in which the path 0 → 7 takes the three axes.
constexpr std::array<std::array<int, 4>, 6> kTetrahedra{{
    {0, 1, 3, 7},
    {0, 1, 5, 7},
    {0, 2, 3, 7},
    {0, 2, 6, 7},
    {0, 4, 5, 7},
    {0, 4, 6, 7},
}};

// A signed field over the grid padded by one layer of outside points: inside where > 0.
class Field {
  public:
    Field(const Volume& v, const MeshParams& p) : v_(v), p_(p) {
        zPositions_ = v.zPositionsUm();
        const auto channel = channelOf(p.source);
        for (const cv::Mat& plane :
             channel ? v.planes().labels[static_cast<std::size_t>(*channel)] : v.planes().density) {
            planes_.push_back(plane.data);
        }
    }

    int nx() const { return v_.width(); }
    int ny() const { return v_.height(); }
    int nz() const { return v_.depth(); }
    bool inGrid(int x, int y, int z) const {
        return x >= 0 && y >= 0 && z >= 0 && x < nx() && y < ny() && z < nz();
    }

    // The field at the 8 corners of the cube with lower corner (x, y, z); corner bits: 1 = +x,
    // 2 = +y, 4 = +z.
    std::array<float, 8> cube(int x, int y, int z) const {
        std::array<float, 8> f;
        for (int c = 0; c < 8; ++c) {
            f[static_cast<std::size_t>(c)] = at(x + (c & 1), y + ((c >> 1) & 1), z + (c >> 2));
        }
        return f;
    }

    // Outside the grid: -1 (outside).
    float at(int x, int y, int z) const {
        if (!inGrid(x, y, z)) {
            return -1.0f;
        }
        const std::size_t i = static_cast<std::size_t>(x) +
                              static_cast<std::size_t>(nx()) * static_cast<std::size_t>(y);
        if (const auto channel = channelOf(p_.source)) {
            const std::uint8_t label = planes_[static_cast<std::size_t>(z)][i];
            const bool inside = p_.label > 0 ? label == p_.label : label != 0;
            return inside ? 1.0f : -1.0f;
        }
        const double value =
            v_.bits() == 16
                ? reinterpret_cast<const std::uint16_t*>(planes_[static_cast<std::size_t>(z)])[i] /
                      257.0
                : static_cast<double>(planes_[static_cast<std::size_t>(z)][i]);
        const double f = p_.inside == MeshInside::Below ? p_.level - value : value - p_.level;
        // A sample exactly at the level counts as outside; keep it off zero so edges interpolate.
        return static_cast<float>(f > 0 ? f : std::min(f, -1e-6));
    }

    // µm position of index-space point (x, y, z); z between slice centres (or half a slice
    // beyond the first and last).
    std::array<float, 3> physical(double x, double y, double z) const {
        const auto zAt = [&](int k) {
            if (k < 0) {
                return zPositions_.front() - v_.thicknessesUm().front();
            }
            if (k >= nz()) {
                return zPositions_.back() + v_.thicknessesUm().back();
            }
            return zPositions_[static_cast<std::size_t>(k)];
        };
        const int z0 = static_cast<int>(std::floor(z));
        const double w = z - z0;
        const double zUm = w == 0 ? zAt(z0) : zAt(z0) + w * (zAt(z0 + 1) - zAt(z0));
        return {static_cast<float>(x * v_.spacingXUm()), static_cast<float>(y * v_.spacingYUm()),
                static_cast<float>(zUm)};
    }

  private:
    const Volume& v_;
    const MeshParams& p_;
    std::vector<double> zPositions_;
    std::vector<const std::uint8_t*> planes_;  // [z]: the field's channel (density or labels)
};

class SurfaceBuilder {
  public:
    explicit SurfaceBuilder(const Field& field) : field_(field) {}

    // Adds the surface crossing the cube with lower corner (x, y, z).
    Status addCube(int x, int y, int z) {
        const std::array<float, 8> f = field_.cube(x, y, z);
        const auto insideCount = std::count_if(f.begin(), f.end(), [](float v) { return v > 0; });
        if (insideCount == 0 || insideCount == 8) {
            return {};
        }
        for (const auto& tet : kTetrahedra) {
            if (auto ok = addTetrahedron(x, y, z, tet, f); !ok) {
                return ok;
            }
        }
        return {};
    }

    Mesh take() { return std::move(mesh_); }

  private:
    struct Corner {
        int x;
        int y;
        int z;
        float f;
    };

    Status addTetrahedron(int x, int y, int z, const std::array<int, 4>& tet,
                          const std::array<float, 8>& f) {
        std::array<Corner, 4> v;
        std::array<int, 4> inside{};
        std::array<int, 4> outside{};
        int ni = 0;
        int no = 0;
        for (int i = 0; i < 4; ++i) {
            const int c = tet[static_cast<std::size_t>(i)];
            v[static_cast<std::size_t>(i)] = {x + (c & 1), y + ((c >> 1) & 1), z + (c >> 2),
                                              f[static_cast<std::size_t>(c)]};
            if (v[static_cast<std::size_t>(i)].f > 0) {
                inside[static_cast<std::size_t>(ni++)] = i;
            } else {
                outside[static_cast<std::size_t>(no++)] = i;
            }
        }
        if (ni == 0 || ni == 4) {
            return {};
        }
        // Outward: from the inside corners toward the outside ones, in µm (the sign of a
        // projection onto a normal is not kept by anisotropic scaling).
        std::array<double, 3> out{};
        for (int i = 0; i < 4; ++i) {
            const auto& c = v[static_cast<std::size_t>(i)];
            const double sign = c.f > 0 ? -1.0 / ni : 1.0 / no;
            const auto p = field_.physical(c.x, c.y, c.z);
            for (int a = 0; a < 3; ++a) {
                out[static_cast<std::size_t>(a)] += sign * p[static_cast<std::size_t>(a)];
            }
        }
        // The vertices on the edges (from, to) of the tetrahedron, in that order.
        const auto vertices = [&](std::initializer_list<std::pair<int, int>> edges,
                                  std::array<std::uint32_t, 4>& found) -> Status {
            std::size_t k = 0;
            for (const auto& [from, to] : edges) {
                auto vertex =
                    vertexOn(v[static_cast<std::size_t>(from)], v[static_cast<std::size_t>(to)]);
                if (!vertex) {
                    return tl::unexpected(vertex.error());
                }
                found[k++] = *vertex;
            }
            return {};
        };
        std::array<std::uint32_t, 4> t{};
        if (ni == 1 || ni == 3) {
            // One corner apart from the other three: one triangle across its three edges.
            const int apex = ni == 1 ? inside[0] : outside[0];
            const int o[3] = {(apex + 1) % 4, (apex + 2) % 4, (apex + 3) % 4};
            if (auto ok = vertices({{apex, o[0]}, {apex, o[1]}, {apex, o[2]}}, t); !ok) {
                return ok;
            }
            addTriangle(t[0], t[1], t[2], out);
            return {};
        }
        // Two and two: a quad through the four edges between the pairs, as two triangles.
        if (auto ok = vertices({{inside[0], outside[0]},
                                {inside[0], outside[1]},
                                {inside[1], outside[1]},
                                {inside[1], outside[0]}},
                               t);
            !ok) {
            return ok;
        }
        addTriangle(t[0], t[1], t[2], out);
        addTriangle(t[0], t[2], t[3], out);
        return {};
    }

    // The vertex where the surface crosses the edge from inside corner `a` to outside corner `b`
    // (or the reverse), shared by every triangle that uses this edge.
    Result<std::uint32_t> vertexOn(Corner a, Corner b) {
        if (a.x > b.x || a.y > b.y || a.z > b.z) {
            std::swap(a, b);  // edges run from their lower to their upper corner
        }
        const std::uint64_t px = static_cast<std::uint64_t>(field_.nx()) + 2;
        const std::uint64_t py = static_cast<std::uint64_t>(field_.ny()) + 2;
        const std::uint64_t lower =
            static_cast<std::uint64_t>(a.x + 1) +
            px * (static_cast<std::uint64_t>(a.y + 1) + py * static_cast<std::uint64_t>(a.z + 1));
        const std::uint64_t direction =
            static_cast<std::uint64_t>((b.x - a.x) | ((b.y - a.y) << 1) | ((b.z - a.z) << 2));
        const std::uint64_t key = lower * 8 + direction;
        if (const auto it = vertices_.find(key); it != vertices_.end()) {
            return it->second;
        }
        if (mesh_.vertices.size() >= 0xffffffffu) {
            return fail(ErrorCode::ResourceExhausted, "mesh: more than 2^32 vertices");
        }
        // Where the field crosses zero; an edge to a point outside the grid is cut halfway (the
        // volume's face), and the fraction stays off the corners so no triangle collapses.
        double t = 0.5;
        if (field_.inGrid(a.x, a.y, a.z) && field_.inGrid(b.x, b.y, b.z)) {
            t = std::clamp(static_cast<double>(a.f) / (static_cast<double>(a.f) - b.f), 1e-3,
                           1.0 - 1e-3);
        }
        const auto index = static_cast<std::uint32_t>(mesh_.vertices.size());
        mesh_.vertices.push_back(
            field_.physical(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.z + t * (b.z - a.z)));
        vertices_.emplace(key, index);
        return index;
    }

    // Appends triangle (i, j, k), turned so its normal has a positive component along `out`.
    void addTriangle(std::uint32_t i, std::uint32_t j, std::uint32_t k,
                     const std::array<double, 3>& out) {
        const auto& p = mesh_.vertices[i];
        const auto& q = mesh_.vertices[j];
        const auto& r = mesh_.vertices[k];
        const double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
        const double w[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
        const double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                             u[0] * w[1] - u[1] * w[0]};
        const double along = n[0] * out[0] + n[1] * out[1] + n[2] * out[2];
        mesh_.triangles.push_back(along >= 0 ? std::array<std::uint32_t, 3>{i, j, k}
                                             : std::array<std::uint32_t, 3>{i, k, j});
    }

    const Field& field_;
    Mesh mesh_;
    std::unordered_map<std::uint64_t, std::uint32_t> vertices_;
};

void appendBytes(std::vector<std::uint8_t>& out, const void* data, std::size_t size) {
    const auto* bytes = static_cast<const std::uint8_t*>(data);
    out.insert(out.end(), bytes, bytes + size);
}

std::vector<std::uint8_t> encodePly(const Mesh& mesh) {
    const std::string header =
        "ply\nformat binary_little_endian 1.0\n"
        "comment microvol surface; coordinates in micrometre\n"
        "element vertex " +
        std::to_string(mesh.vertices.size()) +
        "\nproperty float x\nproperty float y\nproperty float z\n"
        "element face " +
        std::to_string(mesh.triangles.size()) +
        "\nproperty list uchar uint vertex_indices\nend_header\n";
    std::vector<std::uint8_t> out;
    out.reserve(header.size() + mesh.vertices.size() * 12 + mesh.triangles.size() * 13);
    appendBytes(out, header.data(), header.size());
    for (const auto& v : mesh.vertices) {
        appendBytes(out, v.data(), sizeof(float) * 3);
    }
    for (const auto& t : mesh.triangles) {
        out.push_back(3);
        appendBytes(out, t.data(), sizeof(std::uint32_t) * 3);
    }
    return out;
}

std::vector<std::uint8_t> encodeStl(const Mesh& mesh) {
    std::vector<std::uint8_t> out;
    out.reserve(84 + mesh.triangles.size() * 50);
    std::array<char, 80> header{};
    const std::string_view title = "microvol surface; coordinates in micrometre";
    std::memcpy(header.data(), title.data(), title.size());
    appendBytes(out, header.data(), header.size());
    const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
    appendBytes(out, &count, sizeof count);
    for (const auto& t : mesh.triangles) {
        const auto& p = mesh.vertices[t[0]];
        const auto& q = mesh.vertices[t[1]];
        const auto& r = mesh.vertices[t[2]];
        const float u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
        const float w[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
        float n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                      u[0] * w[1] - u[1] * w[0]};
        const float length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (float& c : n) {
            c = length > 0 ? c / length : 0.0f;
        }
        appendBytes(out, n, sizeof n);
        for (const auto* v : {&p, &q, &r}) {
            appendBytes(out, v->data(), sizeof(float) * 3);
        }
        const std::uint16_t attributes = 0;
        appendBytes(out, &attributes, sizeof attributes);
    }
    return out;
}

}  // namespace

std::string_view meshSourceName(MeshSource source) {
    return kSourceNames.name(source);
}
Result<MeshSource> parseMeshSource(std::string_view name) {
    return kSourceNames.parse(name, "mesh: source");
}
std::string_view meshInsideName(MeshInside inside) {
    return kInsideNames.name(inside);
}
Result<MeshInside> parseMeshInside(std::string_view name) {
    return kInsideNames.parse(name, "mesh: inside");
}
std::string_view meshFormatName(MeshFormat format) {
    return kFormatNames.name(format);
}

Status validate(const MeshParams& p) {
    if (p.decimate < 1 || p.decimate > kMaxMeshDecimate) {
        return fail(ErrorCode::InvalidArgument, "mesh: decimate must be within 1..{}, got {}",
                    kMaxMeshDecimate, p.decimate);
    }
    if (!(p.level >= 0 && p.level <= 255)) {
        return fail(ErrorCode::InvalidArgument, "mesh: iso level must be within [0, 255], got {}",
                    p.level);
    }
    if (p.label < 0 || p.label > 255) {
        return fail(ErrorCode::InvalidArgument, "mesh: label must be within 0..255, got {}",
                    p.label);
    }
    return {};
}

namespace {

// The volume the surface is taken from: `volume` itself, or reduced by `decimate` in x and y
// (the channel the mesh reads only).
Result<Volume> meshVolume(const Volume& volume, const MeshParams& params) {
    if (params.decimate == 1) {
        return volume;
    }
    const int f = params.decimate;
    const cv::Size size(std::max(1, volume.width() / f), std::max(1, volume.height() / f));
    const auto channel = channelOf(params.source);
    Volume::Planes planes;
    for (int z = 0; z < volume.depth(); ++z) {
        cv::Mat density;
        if (channel) {
            // Labels are categories: each block's first voxel, never a blend.
            density = cv::Mat(size, volume.slice(z).type(), cv::Scalar::all(0));
            cv::Mat labels;
            cv::resize(volume.labelSlice(z, *channel), labels, size, 0, 0, cv::INTER_NEAREST);
            planes.labels[static_cast<std::size_t>(*channel)].push_back(labels);
        } else {
            cv::resize(volume.slice(z), density, size, 0, 0, cv::INTER_AREA);
        }
        planes.density.push_back(density);
    }
    const double sx = volume.spacingXUm() * volume.width() / size.width;
    const double sy = volume.spacingYUm() * volume.height() / size.height;
    return Volume::fromPlanes(std::move(planes), volume.thicknessesUm(), sx, sy);
}

// The volume a mesh is taken from, once its parameters are checked against `volume`.
Result<Volume> meshSource(const Volume& volume, const MeshParams& params) {
    if (auto ok = validate(params); !ok) {
        return tl::unexpected(ok.error());
    }
    if (const auto channel = channelOf(params.source); channel && !volume.hasLabels(*channel)) {
        return fail(ErrorCode::InvalidArgument,
                    "mesh: the volume has no {} channel (process the slices with {}, or mesh the "
                    "density)",
                    labelChannelName(*channel),
                    *channel == LabelChannel::Nuclei ? "segmentation" : "zones");
    }
    return meshVolume(volume, params);
}

// Every cube of the padded grid, slab by slab (lower corners from -1, the outside layer, to
// n - 1), with cancellation and progress per slab.
template <typename CubeFunction>
Status forEachCube(const Volume& volume, const CancelCheck& cancelled, const MeshProgress& progress,
                   CubeFunction&& cube) {
    const int slabs = volume.depth() + 1;
    for (int z = -1; z < volume.depth(); ++z) {
        if (auto ok = checkCancelled(cancelled, "mesh"); !ok) {
            return ok;
        }
        for (int y = -1; y < volume.height(); ++y) {
            for (int x = -1; x < volume.width(); ++x) {
                if (auto ok = cube(x, y, z); !ok) {
                    return ok;
                }
            }
        }
        if (progress) {
            progress(z + 2, slabs);
        }
    }
    return {};
}

// Triangles a cube's six tetrahedra make: one where one corner differs from the other three,
// two where they split two and two (SurfaceBuilder::addTetrahedron).
int trianglesIn(const std::array<float, 8>& f) {
    int triangles = 0;
    for (const auto& tet : kTetrahedra) {
        int inside = 0;
        for (const int c : tet) {
            inside += f[static_cast<std::size_t>(c)] > 0 ? 1 : 0;
        }
        triangles += inside == 2 ? 2 : (inside == 1 || inside == 3 ? 1 : 0);
    }
    return triangles;
}

}  // namespace

Result<MeshEstimate> estimateSurface(const Volume& volume, const MeshParams& params,
                                     const CancelCheck& cancelled, const MeshProgress& progress) {
    auto source = meshSource(volume, params);
    if (!source) {
        return tl::unexpected(source.error());
    }
    const Field field(*source, params);
    MeshEstimate estimate;
    auto counted = forEachCube(*source, cancelled, progress, [&](int x, int y, int z) -> Status {
        estimate.triangles += static_cast<std::uint64_t>(trianglesIn(field.cube(x, y, z)));
        return {};
    });
    if (!counted) {
        return tl::unexpected(counted.error());
    }
    estimate.vertices = estimate.triangles / 2 + (estimate.triangles > 0 ? 2 : 0);
    return estimate;
}

Result<Mesh> extractSurface(const Volume& volume, const MeshParams& params,
                            const CancelCheck& cancelled, const MeshProgress& progress) {
    auto source = meshSource(volume, params);
    if (!source) {
        return tl::unexpected(source.error());
    }
    const Field field(*source, params);
    SurfaceBuilder builder(field);
    auto built = forEachCube(*source, cancelled, progress,
                             [&](int x, int y, int z) { return builder.addCube(x, y, z); });
    if (!built) {
        return tl::unexpected(built.error());
    }
    return builder.take();
}

std::vector<std::uint8_t> encodeMesh(const Mesh& mesh, MeshFormat format) {
    return format == MeshFormat::Ply ? encodePly(mesh) : encodeStl(mesh);
}

Status writeMesh(const std::filesystem::path& path, const Mesh& mesh, MeshFormat format) {
    auto temp = tempPathFor(path);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    const std::vector<std::uint8_t> bytes = encodeMesh(mesh, format);
    {
        std::ofstream file(*temp, std::ios::binary | std::ios::trunc);
        file.write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
        if (!file) {
            std::filesystem::remove(*temp);
            return fail(ErrorCode::Io, "mesh: cannot write {}", path.string());
        }
    }
    return commitFile(*temp, path);
}

}  // namespace microvol::pipeline
