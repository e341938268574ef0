// Surface meshes against closed forms (a sphere's radius, a box's faces) and topology (closed,
// consistently oriented, genus 0), and the files against an independent reader (python3-meshio).

#include "pipeline/export/mesh.h"

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "pipeline/export/export_format.h"
#include "tests/support/scratch.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr double kSpacingXY = 0.5;

// A sphere of radius `radius` µm around `centre` (µm) as a density that falls linearly with the
// distance from the centre, 128 exactly on the sphere (bright inside), on slices of the given
// thicknesses.
Volume sphereVolume(const std::vector<double>& thicknesses, double radius,
                    const std::array<double, 3>& centre) {
    auto v = Volume::create(48, 44, thicknesses, 8, kSpacingXY, kSpacingXY);
    EXPECT_TRUE(v);
    const auto z = v->zPositionsUm();
    for (int k = 0; k < v->depth(); ++k) {
        cv::Mat s = v->slice(k);
        for (int y = 0; y < s.rows; ++y) {
            for (int x = 0; x < s.cols; ++x) {
                const double d = std::hypot(x * kSpacingXY - centre[0], y * kSpacingXY - centre[1],
                                            z[static_cast<std::size_t>(k)] - centre[2]);
                s.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(
                    std::lround(std::clamp(128.0 + 12.0 * (radius - d), 0.0, 255.0)));
            }
        }
    }
    return *v;
}

// Each undirected edge in exactly two triangles, each directed edge in exactly one (a closed,
// consistently oriented surface), and V − E + F.
struct Topology {
    bool closed = true;
    bool oriented = true;
    long euler = 0;
};
Topology topology(const Mesh& m) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (const auto& t : m.triangles) {
        for (int i = 0; i < 3; ++i) {
            ++directed[{t[static_cast<std::size_t>(i)], t[static_cast<std::size_t>((i + 1) % 3)]}];
        }
    }
    Topology result;
    std::set<std::pair<std::uint32_t, std::uint32_t>> undirected;
    for (const auto& [edge, count] : directed) {
        result.oriented = result.oriented && count == 1;
        const bool twin = directed.count({edge.second, edge.first}) == 1;
        result.closed = result.closed && twin;
        undirected.insert(std::minmax(edge.first, edge.second));
    }
    result.euler = static_cast<long>(m.vertices.size()) - static_cast<long>(undirected.size()) +
                   static_cast<long>(m.triangles.size());
    return result;
}

// Purpose: a cancelled mesh extraction stops within one slab of cubes. Example failure: an
// abandoned mesh export running for minutes.
TEST(Mesh, ACancelledExtractionStopsWithinASlab) {
    const Volume v = sphereVolume(std::vector<double>(13, 1.5), 7.0, {11.8, 10.6, 9.1});
    MeshParams p;
    p.inside = MeshInside::Above;
    int asked = 0;
    auto mesh = extractSurface(v, p, [&] { return ++asked > 4; });
    ASSERT_FALSE(mesh);
    EXPECT_EQ(mesh.error().code(), ErrorCode::Cancelled);
    EXPECT_EQ(asked, 5);
    EXPECT_TRUE(extractSurface(v, p, [] { return false; }));
}

TEST(Mesh, SphereHasItsRadiusInMicrometresAndIsClosed) {
    // Anisotropic: 0.5 µm pixels, 1.5 µm slices.
    const double radius = 7.0;
    const std::array<double, 3> centre{11.8, 10.6, 9.1};
    const Volume v = sphereVolume(std::vector<double>(13, 1.5), radius, centre);
    MeshParams p;
    p.level = 128;
    p.inside = MeshInside::Above;
    auto mesh = extractSurface(v, p);
    ASSERT_TRUE(mesh) << mesh.error().message();
    ASSERT_GT(mesh->triangles.size(), 500u);
    double sum = 0;
    double worst = 0;
    for (const auto& vertex : mesh->vertices) {
        const double d =
            std::hypot(vertex[0] - centre[0], vertex[1] - centre[1], vertex[2] - centre[2]);
        sum += d;
        worst = std::max(worst, std::abs(d - radius));
    }
    // Two errors, both small against a voxel: the distance is not linear along an edge (its
    // chord error is at most h²/(8R), 0.05 µm for the longest edge here, h = 1.66 µm, and pulls
    // vertices inward), and the samples are rounded to gray levels (±0.5 / 12 µm).
    EXPECT_NEAR(sum / static_cast<double>(mesh->vertices.size()), radius, 0.05);
    EXPECT_LT(worst, 0.05 + 0.5 / 12.0 + 0.01);
    const Topology t = topology(*mesh);
    EXPECT_TRUE(t.closed);
    EXPECT_TRUE(t.oriented);
    EXPECT_EQ(t.euler, 2);  // a sphere
    // Normals point away from the centre.
    int inward = 0;
    for (const auto& tri : mesh->triangles) {
        const auto& a = mesh->vertices[tri[0]];
        const auto& b = mesh->vertices[tri[1]];
        const auto& c = mesh->vertices[tri[2]];
        const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                             u[0] * w[1] - u[1] * w[0]};
        const double out =
            n[0] * (a[0] - centre[0]) + n[1] * (a[1] - centre[1]) + n[2] * (a[2] - centre[2]);
        inward += out < 0 ? 1 : 0;
    }
    EXPECT_EQ(inward, 0);
}

TEST(Mesh, SurfaceCutByTheVolumeClosesOnItsFacesWithTheSliceThicknesses) {
    // Everything inside (dark tissue, inside below the level): the surface is the volume's box,
    // from -half a pixel to width - half a pixel, and in z from 0 to the summed thicknesses.
    auto v = Volume::create(6, 5, {2.0, 3.0, 5.0}, 8, 0.5, 0.25);
    ASSERT_TRUE(v);
    MeshParams p;
    p.level = 100;  // all samples are 0 < 100
    auto mesh = extractSurface(*v, p);
    ASSERT_TRUE(mesh) << mesh.error().message();
    std::array<float, 3> lo{1e9f, 1e9f, 1e9f};
    std::array<float, 3> hi{-1e9f, -1e9f, -1e9f};
    for (const auto& vertex : mesh->vertices) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], vertex[a]);
            hi[a] = std::max(hi[a], vertex[a]);
        }
    }
    EXPECT_FLOAT_EQ(lo[0], -0.25f);
    EXPECT_FLOAT_EQ(hi[0], 5.5f * 0.5f);
    EXPECT_FLOAT_EQ(lo[1], -0.125f);
    EXPECT_FLOAT_EQ(hi[1], 4.5f * 0.25f);
    EXPECT_FLOAT_EQ(lo[2], 0.0f);
    EXPECT_FLOAT_EQ(hi[2], 10.0f);
    const Topology t = topology(*mesh);
    EXPECT_TRUE(t.closed);
    EXPECT_TRUE(t.oriented);
    EXPECT_EQ(t.euler, 2);
}

TEST(Mesh, LabelsGiveTheBoundaryOfTheLabelledVoxels) {
    auto v = Volume::create(10, 10, std::vector<double>(6, 1.0), 8, 1.0, 1.0);
    ASSERT_TRUE(v);
    MeshParams p;
    p.source = MeshSource::Labels;
    auto none = extractSurface(*v, p);
    ASSERT_FALSE(none);
    EXPECT_EQ(none.error().code(), ErrorCode::InvalidArgument);
    v->enableLabels(LabelChannel::Nuclei);
    // Two separate blocks with labels 1 and 2.
    v->labelSlice(2, LabelChannel::Nuclei)(cv::Rect(1, 1, 3, 3)).setTo(cv::Scalar(1));
    v->labelSlice(3, LabelChannel::Nuclei)(cv::Rect(1, 1, 3, 3)).setTo(cv::Scalar(1));
    v->labelSlice(2, LabelChannel::Nuclei)(cv::Rect(6, 6, 2, 2)).setTo(cv::Scalar(2));
    auto both = extractSurface(*v, p);
    ASSERT_TRUE(both) << both.error().message();
    EXPECT_EQ(topology(*both).euler, 4);  // two spheres
    p.label = 2;
    auto second = extractSurface(*v, p);
    ASSERT_TRUE(second);
    const Topology t = topology(*second);
    EXPECT_TRUE(t.closed);
    EXPECT_EQ(t.euler, 2);
    for (const auto& vertex : second->vertices) {
        EXPECT_GE(vertex[0], 5.5f - 1e-4f);  // halfway between labelled and unlabelled voxels
        EXPECT_LE(vertex[0], 7.5f + 1e-4f);
    }
    // The zones channel is its own: none yet, then one block.
    p.source = MeshSource::Zones;
    p.label = 0;
    const auto noZones = extractSurface(*v, p);
    ASSERT_FALSE(noZones);
    EXPECT_NE(noZones.error().message().find("no zones channel"), std::string::npos)
        << noZones.error().message();
    v->enableLabels(LabelChannel::Zones);
    v->labelSlice(1, LabelChannel::Zones)(cv::Rect(2, 2, 5, 5)).setTo(cv::Scalar(4));
    auto zone = extractSurface(*v, p);
    ASSERT_TRUE(zone) << zone.error().message();
    EXPECT_TRUE(topology(*zone).closed);
    EXPECT_EQ(topology(*zone).euler, 2);
}

TEST(Mesh, ValidatesParameters) {
    auto v = Volume::create(4, 4, {1.0, 1.0}, 8, 1.0, 1.0);
    ASSERT_TRUE(v);
    MeshParams p;
    p.level = 300;
    auto r = extractSurface(*v, p);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message().find("iso level must be within [0, 255], got 300"),
              std::string::npos)
        << r.error().message();
    p.level = 10;
    p.label = 256;
    EXPECT_FALSE(extractSurface(*v, p));
    const auto unknown = parseExportFormat("obj");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("valid: ome-tiff, ome-zarr, ply, stl"),
              std::string::npos)
        << unknown.error().message();
    EXPECT_EQ(meshFormatOf(*parseExportFormat("stl")), MeshFormat::Stl);
    EXPECT_FALSE(meshFormatOf(*parseExportFormat("ome-tiff")));
    // By the output's name (export without --format, build's -o).
    EXPECT_EQ(exportFormatOfName("a/v.ome.tif"), ExportFormat::OmeTiff);
    EXPECT_EQ(exportFormatOfName("v.tiff"), ExportFormat::OmeTiff);
    EXPECT_EQ(exportFormatOfName("v.ome.zarr/"), ExportFormat::OmeZarr);
    EXPECT_EQ(exportFormatOfName("v.zarr"), ExportFormat::OmeZarr);
    EXPECT_EQ(exportFormatOfName("v.ply"), ExportFormat::Ply);
    EXPECT_EQ(exportFormatOfName("v.stl"), ExportFormat::Stl);
    for (const char* other : {"v.png", "v.tif.png", ".tif", "zarr", "v.ome", ""}) {
        EXPECT_FALSE(exportFormatOfName(other)) << other;
    }
}

// Purpose: the estimate that bounds a daemon export counts exactly the triangles the mesh gets,
// for iso-surfaces and label boundaries, at full and reduced detail; progress reaches every
// slab in order. Example failure: an estimate from another traversal than the extraction's.
TEST(Mesh, TheEstimateCountsTheTrianglesTheMeshGets) {
    Volume v = sphereVolume(std::vector<double>(13, 1.5), 7.0, {11.8, 10.6, 9.1});
    v.enableLabels(LabelChannel::Nuclei);
    v.labelSlice(5, LabelChannel::Nuclei)(cv::Rect(10, 12, 9, 7)).setTo(cv::Scalar(3));
    v.labelSlice(6, LabelChannel::Nuclei)(cv::Rect(12, 12, 9, 9)).setTo(cv::Scalar(3));
    for (const MeshSource source : {MeshSource::Density, MeshSource::Labels}) {
        for (const int decimate : {1, 2, 3}) {
            MeshParams p;
            p.source = source;
            p.inside = MeshInside::Above;
            p.decimate = decimate;
            std::vector<int> slabs;
            auto estimate = estimateSurface(v, p, {}, [&](int done, int total) {
                slabs.push_back(done);
                EXPECT_EQ(total, v.depth() + 1);
            });
            auto mesh = extractSurface(v, p);
            ASSERT_TRUE(estimate && mesh) << meshSourceName(source) << " " << decimate;
            EXPECT_GT(mesh->triangles.size(), 20u);
            EXPECT_EQ(estimate->triangles, mesh->triangles.size())
                << meshSourceName(source) << " decimate " << decimate;
            EXPECT_EQ(estimate->stlBytes(), encodeMesh(*mesh, MeshFormat::Stl).size());
            // Closed surfaces of genus 0: the vertex estimate is exact for each sphere.
            EXPECT_NEAR(static_cast<double>(estimate->vertices),
                        static_cast<double>(mesh->vertices.size()), 2.0);
            ASSERT_EQ(slabs.size(), static_cast<std::size_t>(v.depth() + 1));
            for (std::size_t i = 0; i < slabs.size(); ++i) {
                EXPECT_EQ(slabs[i], static_cast<int>(i) + 1);
            }
        }
    }
}

// Purpose: decimation keeps the surface where it was (a sphere's radius, within the coarser
// voxels) with far fewer triangles, and is validated. Example failure: a reduced volume whose
// spacing was not scaled (a sphere shrunk by the factor).
TEST(Mesh, DecimationKeepsTheSurfaceWithFewerTriangles) {
    const double radius = 7.0;
    const std::array<double, 3> centre{11.8, 10.6, 9.1};
    const Volume v = sphereVolume(std::vector<double>(13, 1.5), radius, centre);
    MeshParams p;
    p.inside = MeshInside::Above;
    auto full = extractSurface(v, p);
    p.decimate = 2;
    auto coarse = extractSurface(v, p);
    ASSERT_TRUE(full && coarse);
    EXPECT_LT(coarse->triangles.size(), full->triangles.size() * 6 / 10);
    double sum = 0;
    for (const auto& vertex : coarse->vertices) {
        sum += std::hypot(vertex[0] - centre[0], vertex[1] - centre[1], vertex[2] - centre[2]);
    }
    // The 2×2 mean moves the grid by half a fine voxel (0.25 µm) and blurs the ramp slightly.
    EXPECT_NEAR(sum / static_cast<double>(coarse->vertices.size()), radius, 0.4);
    EXPECT_TRUE(topology(*coarse).closed);
    for (const int bad : {0, kMaxMeshDecimate + 1}) {
        p.decimate = bad;
        auto refused = estimateSurface(v, p);
        ASSERT_FALSE(refused);
        EXPECT_NE(refused.error().message().find("decimate must be within 1..16"),
                  std::string::npos)
            << refused.error().message();
    }
}

TEST(Mesh, PlyAndStlReadBackWithMeshio) {
    if (testing::runCommand("/usr/bin/python3 -c 'import meshio'").exitCode != 0) {
        GTEST_SKIP() << "python3-meshio is not installed (scripts/setup.sh installs it)";
    }
    testing::ScratchDir scratch("microvol-mesh");
    const double radius = 6.0;
    const std::array<double, 3> centre{12.0, 11.0, 8.0};
    const Volume v = sphereVolume(std::vector<double>(11, 1.5), radius, centre);
    MeshParams p;
    p.inside = MeshInside::Above;
    auto mesh = extractSurface(v, p);
    ASSERT_TRUE(mesh);
    for (MeshFormat format : {MeshFormat::Ply, MeshFormat::Stl}) {
        const fs::path file = scratch.path() / ("sphere." + std::string(meshFormatName(format)));
        ASSERT_TRUE(writeMesh(file, *mesh, format));
        // meshio merges STL's per-facet vertices back into shared points.
        const auto [status, out] = testing::runCommand(
            "/usr/bin/python3 -c \"import meshio, numpy; m = meshio.read('" + file.string() +
            "'); p = m.points; c = m.cells_dict['triangle']; "
            "print(len(p), len(c), *p.min(axis=0), *p.max(axis=0))\"");
        ASSERT_EQ(status, 0) << out;
        std::istringstream fields(out);
        std::size_t points = 0;
        std::size_t cells = 0;
        std::array<double, 3> lo{};
        std::array<double, 3> hi{};
        fields >> points >> cells >> lo[0] >> lo[1] >> lo[2] >> hi[0] >> hi[1] >> hi[2];
        ASSERT_TRUE(fields) << out;
        EXPECT_EQ(cells, mesh->triangles.size()) << meshFormatName(format);
        if (format == MeshFormat::Ply) {
            EXPECT_EQ(points, mesh->vertices.size());
        }
        for (int a = 0; a < 3; ++a) {
            EXPECT_NEAR(lo[static_cast<std::size_t>(a)],
                        centre[static_cast<std::size_t>(a)] - radius, 0.1)
                << meshFormatName(format) << " axis " << a;
            EXPECT_NEAR(hi[static_cast<std::size_t>(a)],
                        centre[static_cast<std::size_t>(a)] + radius, 0.1)
                << meshFormatName(format) << " axis " << a;
        }
    }
}

}  // namespace
}  // namespace microvol::pipeline
