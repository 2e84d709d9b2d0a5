// Cube faces: the exact boundary-integral projection against closed forms and brute-force quadrature.
#include <shprobe/cube.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numbers>
#include <random>

#include "support.h"
#include "testing.h"  // src/: the library's test switches

namespace shprobe {
namespace {

constexpr double pi = std::numbers::pi;

std::array<Mat3, 6> standard_frames() {
    std::array<Mat3, 6> f;
    for (int i = 0; i < 6; ++i) f[static_cast<std::size_t>(i)] = standard_face_frame(i);
    return f;
}

using FaceImages = std::array<std::vector<float>, 6>;

FaceImages faces_of(int size, const std::array<Mat3, 6>& frames, CubeGrid grid, const std::function<RGB(const Vec3&)>& radiance) {
    FaceImages out;
    for (int f = 0; f < 6; ++f) {
        std::vector<float>& px = out[static_cast<std::size_t>(f)];
        px.resize(static_cast<std::size_t>(size) * size * 3);
        for (int b = 0; b < size; ++b)
            for (int a = 0; a < size; ++a) {
                const RGB v = radiance(cube_texel_direction(frames[static_cast<std::size_t>(f)], size, grid, a, b));
                for (int c = 0; c < 3; ++c) px[(static_cast<std::size_t>(b) * size + a) * 3 + c] = static_cast<float>(v[c]);
            }
    }
    return out;
}

SHCoefficients project_faces(const FaceImages& faces, int size, int order, const std::array<Mat3, 6>& frames,
                             CubeGrid grid = CubeGrid::cells, int band = 7) {
    CubeProjector p(size, order, frames, grid);
    for (int f = 0; f < 6; ++f)
        for (int y = 0; y < size; y += band) {
            RowBand b;
            b.first_row = y;
            b.rows = std::min(band, size - y);
            b.end_column = size;
            b.channels = 3;
            b.row_stride = static_cast<std::size_t>(size) * 3;
            b.data = faces[static_cast<std::size_t>(f)].data() + static_cast<std::size_t>(y) * b.row_stride;
            p.add_face_rows(f, b);
        }
    return p.result().coefficients;
}

using test::max_abs_difference;

// The projector keeps the face grid's geometry for all six faces when it fits the limit, and computes
// it for every face and vertex row when it does not: the same bits either way, for both grids, at
// orders 2 and 8, with the faces fed one after another and row by row in turn.
TEST(CubeGeometryTable, SameBitsWithAndWithoutTheTable) {
    const std::array<Mat3, 6> frames = standard_frames();
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<float> u(-0.5f, 8.0f);
    for (CubeGrid grid : {CubeGrid::cells, CubeGrid::points})
        for (int size : {1, 2, 37, 130})
            for (int order : {2, 8}) {
                FaceImages faces;
                for (auto& px : faces) {
                    px.resize(static_cast<std::size_t>(size) * size * 3);
                    for (float& v : px) v = u(rng);
                }
                auto project = [&](bool interleaved) {
                    CubeProjector p(size, order, frames, grid);
                    auto row = [&](int f, int y) {
                        RowBand b;
                        b.first_row = y;
                        b.rows = 1;
                        b.end_column = size;
                        b.channels = 3;
                        b.row_stride = static_cast<std::size_t>(size) * 3;
                        b.data = faces[static_cast<std::size_t>(f)].data() + static_cast<std::size_t>(y) * b.row_stride;
                        p.add_face_rows(f, b);
                    };
                    if (interleaved)
                        for (int y = 0; y < size; ++y)
                            for (int f = 0; f < 6; ++f) row(f, y);
                    else
                        for (int f = 0; f < 6; ++f)
                            for (int y = 0; y < size; ++y) row(f, y);
                    return p.result().coefficients;
                };
                const SHCoefficients kept = project(false), kept_interleaved = project(true);
                const std::size_t limit = detail::set_cube_geometry_table_limit(0);
                const SHCoefficients computed = project(false), computed_interleaved = project(true);
                detail::set_cube_geometry_table_limit(limit);
                const std::size_t bytes = kept.values.size() * sizeof(RGB);
                EXPECT_EQ(std::memcmp(kept.values.data(), computed.values.data(), bytes), 0) << size << " order " << order;
                EXPECT_EQ(std::memcmp(kept.values.data(), kept_interleaved.values.data(), bytes), 0) << size << " order " << order;
                EXPECT_EQ(std::memcmp(kept.values.data(), computed_interleaved.values.data(), bytes), 0) << size << " order " << order;
            }
}

// Random faces (values in [lo, hi)) for the kernel's bit-for-bit tests.
FaceImages random_faces(int size, int channels, std::uint64_t seed, float lo = -0.5f, float hi = 8.0f) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(lo, hi);
    FaceImages faces;
    for (auto& px : faces) {
        px.resize(static_cast<std::size_t>(size) * size * static_cast<std::size_t>(channels));
        for (float& v : px) v = u(rng);
    }
    return faces;
}

// Projects on `threads` threads (the caller and threads − 1 workers), the faces' rows submitted in
// bands of `band` rows, the six faces' bands of each row range in one submission.
Projection project_async(const FaceImages& faces, int size, int channels, int order, CubeGrid grid, int threads, int band,
                         NonFiniteOptions nonfinite = {}) {
    CubeProjector p(size, order, standard_frames(), grid, nonfinite, threads - 1);
    std::vector<CubeProjector::FaceRows> rows;
    for (int y = 0; y < size; y += band) {
        rows.clear();
        for (int f = 0; f < 6; ++f) {
            RowBand b;
            b.first_row = y;
            b.rows = std::min(band, size - y);
            b.end_column = size;
            b.channels = channels;
            b.row_stride = static_cast<std::size_t>(size) * static_cast<std::size_t>(channels);
            b.data = faces[static_cast<std::size_t>(f)].data() + static_cast<std::size_t>(y) * b.row_stride;
            rows.push_back({f, b});
        }
        p.submit(rows);
    }
    return p.result();
}

bool same_bits(const SHCoefficients& a, const SHCoefficients& b) {
    return a.values.size() == b.values.size() && std::memcmp(a.values.data(), b.values.data(), a.values.size() * sizeof(RGB)) == 0;
}

// The faces are cut into column segments projected on the worker pool; a segment's vertical lines
// are summed in row order, and the rows' sums are added in row order: the same bits on 1, 2, 3 and 7
// threads and for bands of 1, 7 and 64 rows, at orders with a kernel of their own (1 … 8) and beyond
// (10), for faces of one segment a side (37) and of several (130), both grids, grey and RGB.
TEST(CubeKernel, SameBitsForAnyThreadCountAndBandHeight) {
    for (CubeGrid grid : {CubeGrid::cells, CubeGrid::points})
        for (int size : {1, 37, 130})
            for (int channels : {1, 3})
                for (int order : {0, 2, 8, 10}) {
                    if (size == 130 && order == 10) continue;  // the slowest case adds nothing
                    const FaceImages faces = random_faces(size, channels, static_cast<std::uint64_t>(size * 100 + order * 10 + channels));
                    const Projection want = project_async(faces, size, channels, order, grid, 1, size);
                    for (int threads : {1, 2, 3, 7})
                        for (int band : {1, 7, 64}) {
                            const Projection got = project_async(faces, size, channels, order, grid, threads, band);
                            EXPECT_TRUE(same_bits(got.coefficients, want.coefficients))
                                << "size " << size << " channels " << channels << " order " << order << " threads " << threads << " band " << band;
                            EXPECT_EQ(got.census.texels, 6u * static_cast<std::uint64_t>(size) * static_cast<std::uint64_t>(size));
                            EXPECT_EQ(got.census.negative, want.census.negative);
                        }
                }
}

// The AVX2 kernels and the portable ones do the same operations in the same order.
TEST(CubeKernel, Avx2AndPortableAgreeBitForBit) {
    for (int size : {1, 6, 37, 130})
        for (int order : {1, 2, 3, 8, 10}) {
            const FaceImages faces = random_faces(size, 3, static_cast<std::uint64_t>(7 * size + order));
            detail::set_portable_cube_kernel(true);
            const Projection portable = project_async(faces, size, 3, order, CubeGrid::cells, 2, 7);
            const bool avx2 = detail::set_portable_cube_kernel(false);
            const Projection fast = project_async(faces, size, 3, order, CubeGrid::cells, 2, 7);
            if (!avx2) GTEST_SKIP() << "no AVX2 on this machine";
            EXPECT_TRUE(same_bits(portable.coefficients, fast.coefficients)) << "size " << size << " order " << order;
        }
}

// Each texel is counted once, by the segment that owns it, though its left neighbour segment also
// reads it: non-finite and negative texels at the segments' edges (130: segments of 32 vertices from
// 0 and from 66), counted and replaced by the policy, the first one in row order named face-locally.
TEST(CubeKernel, CensusCountsEveryTexelOnceAtSegmentEdges) {
    const int size = 130;
    FaceImages faces = random_faces(size, 3, 11, 0.5f, 2.0f);
    FaceImages zeroed = faces;
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    struct Hot {
        int face, x, y, channel;
        float value;
    };
    const Hot hot[] = {{0, 31, 5, 1, nan}, {0, 32, 5, 0, inf}, {0, 65, 9, 2, -inf}, {2, 66, 0, 0, nan}, {5, 129, 129, 2, inf}};
    const Hot negative[] = {{1, 31, 3, 0, -1.0f}, {1, 32, 3, 2, -2.0f}, {4, 97, 50, 1, -0.25f}};
    for (const Hot& h : hot) {
        faces[static_cast<std::size_t>(h.face)][(static_cast<std::size_t>(h.y) * size + h.x) * 3 + h.channel] = h.value;
        zeroed[static_cast<std::size_t>(h.face)][(static_cast<std::size_t>(h.y) * size + h.x) * 3 + h.channel] = 0.0f;
    }
    for (const Hot& h : negative)
        for (FaceImages* f : {&faces, &zeroed}) (*f)[static_cast<std::size_t>(h.face)][(static_cast<std::size_t>(h.y) * size + h.x) * 3 + h.channel] = h.value;
    const NonFiniteOptions zero{NonFinitePolicy::zero, 0};
    for (int threads : {1, 3}) {
        CubeProjector p(size, 2, standard_frames(), CubeGrid::cells, zero, threads - 1);
        for (int f = 0; f < 6; ++f) {
            RowBand b;
            b.rows = size;
            b.end_column = size;
            b.row_stride = static_cast<std::size_t>(size) * 3;
            b.data = faces[static_cast<std::size_t>(f)].data();
            p.add_face_rows(f, b);
        }
        const Projection got = p.result();
        EXPECT_EQ(got.census.nonfinite, 5u);
        EXPECT_EQ(got.census.negative, 3u);
        ASSERT_TRUE(p.face_census(0).first_nonfinite);
        EXPECT_EQ(p.face_census(0).first_nonfinite->x, 31);
        EXPECT_EQ(p.face_census(0).first_nonfinite->y, 5);
        EXPECT_EQ(p.face_census(0).first_nonfinite->channel, 1);
        EXPECT_EQ(p.face_census(0).nonfinite, 3u);
        EXPECT_EQ(p.face_census(5).first_nonfinite->x, 129);
        EXPECT_FALSE(p.face_census(3).first_nonfinite);
        // Under `zero` the result is that of the faces with zeros in those texels, bit for bit.
        EXPECT_TRUE(same_bits(got.coefficients, project_async(zeroed, size, 3, 2, CubeGrid::cells, threads, size).coefficients));
    }
}

// The furnace: L00 = 2√π, the rest 0, at every face size (1×1 included) and for both grids.
TEST(CubeFurnace, ExactAtEverySize) {
    constexpr double tolerance = 1e-12;
    const double l00 = 2 * std::sqrt(pi);
    const auto frames = standard_frames();
    for (CubeGrid grid : {CubeGrid::cells, CubeGrid::points})
        for (int f : {1, 2, 3, 8, 33, 128}) {
            const SHCoefficients c = project_faces(faces_of(f, frames, grid, [](const Vec3&) { return RGB{1, 1, 1}; }), f, 8, frames, grid);
            EXPECT_NEAR(c.values[0][0], l00, tolerance * l00) << "face " << f;
            for (std::size_t i = 1; i < c.values.size(); ++i) EXPECT_NEAR(c.values[i][1], 0.0, tolerance * l00) << "index " << i << " face " << f;
        }
}

TEST(CubeSolidAngle, FacesSumToTheSphereAndMatchClosedForm) {
    for (int f : {1, 4, 100}) {
        double total = 0;
        for (int b = 0; b < f; ++b)
            for (int a = 0; a < f; ++a) total += cube_texel_solid_angle(f, CubeGrid::cells, a, b);
        EXPECT_NEAR(6 * total, 4 * pi, 1e-13);
    }
    // A whole face is 4π/6; a 2×2 face's texel is a quarter of it.
    EXPECT_NEAR(cube_texel_solid_angle(1, CubeGrid::cells, 0, 0), 4 * pi / 6, 1e-15);
    EXPECT_NEAR(cube_texel_solid_angle(2, CubeGrid::cells, 1, 0), pi / 6, 1e-15);
}

// ∫ over one cube texel of Y_lm by brute force: 40×40 Gauss–Legendre in (u, v) of Y_lm(d)·(1+u²+v²)^(−3/2).
SHCoefficients brute_force_texel(const Mat3& frame, int size, CubeGrid grid, int a, int b, int order) {
    const std::vector<double> u = cube_grid_lines(size, grid);
    const GaussLegendre gl = gauss_legendre(40);
    SHCoefficients out(order);
    std::vector<double> y(static_cast<std::size_t>(coefficient_count(order)));
    const double u0 = u[a], u1 = u[a + 1], v0 = u[b], v1 = u[b + 1];
    for (std::size_t p = 0; p < gl.nodes.size(); ++p)
        for (std::size_t q = 0; q < gl.nodes.size(); ++q) {
            const double uu = u0 + (u1 - u0) * 0.5 * (gl.nodes[p] + 1), vv = v0 + (v1 - v0) * 0.5 * (gl.nodes[q] + 1);
            const double r2 = 1 + uu * uu + vv * vv;
            const double w = gl.weights[p] * gl.weights[q] * 0.25 * (u1 - u0) * (v1 - v0) / (r2 * std::sqrt(r2));
            eval_basis(order, normalized(frame * Vec3{uu, vv, 1}), y.data());
            for (std::size_t i = 0; i < y.size(); ++i)
                for (int c = 0; c < 3; ++c) out.values[i][c] += w * y[i];
        }
    return out;
}

// A single hot texel gives its texel integral; the brute force is good to ~1e-15 here.
TEST(CubeHotTexel, MatchesBruteForceTexelIntegral) {
    const auto frames = standard_frames();
    for (CubeGrid grid : {CubeGrid::cells, CubeGrid::points})
        for (auto [f, face, a, b] : {std::tuple{1, 4, 0, 0}, {4, 0, 1, 2}, {16, 2, 0, 15}, {16, 5, 7, 8}, {32, 3, 31, 0}}) {
            FaceImages faces;
            for (auto& px : faces) px.assign(static_cast<std::size_t>(f) * f * 3, 0.0f);
            for (int c = 0; c < 3; ++c) faces[face][(static_cast<std::size_t>(b) * f + a) * 3 + c] = 1.0f;
            const SHCoefficients got = project_faces(faces, f, 6, frames, grid);
            const SHCoefficients want = brute_force_texel(frames[face], f, grid, a, b, 6);
            const double omega = cube_texel_solid_angle(f, grid, a, b);
            EXPECT_LT(max_abs_difference(got, want), 1e-11 * omega + 1e-15) << "face " << face << " size " << f << " texel " << a << "," << b;
        }
}

// The same smooth environment, sampled on faces, converges to its closed-form coefficients.
TEST(CubeSmooth, ConvergesToClosedForm) {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    SHCoefficients truth(3);
    for (RGB& v : truth.values) v = {u(rng), u(rng), u(rng)};
    const auto frames = standard_frames();
    double previous = 0;
    for (int f : {8, 16, 32, 64}) {
        const double err = max_abs_difference(project_faces(faces_of(f, frames, CubeGrid::cells, [&](const Vec3& d) { return evaluate(truth, d); }), f, 3, frames), truth);
        if (previous > 0) {
            EXPECT_LT(err, previous / 3) << f;
        }
        previous = err;
    }
    EXPECT_LT(previous, 1e-3);
}

// Every edge of a standard face is shared with exactly one other face: points along it (corners
// excepted) lie on the boundary of exactly one other face, inside that face's square.
TEST(CubeFrames, StandardFacesShareEveryEdgeWithOneOtherFace) {
    const auto frames = standard_frames();
    const int n = 16;
    for (int f = 0; f < 6; ++f)
        for (int e = 0; e < 4; ++e)
            for (int k = 1; k < n; ++k) {
                const double t = -1 + 2.0 * k / n;
                const Vec3 local = e == 0 ? Vec3{-1, t, 1} : e == 1 ? Vec3{1, t, 1} : e == 2 ? Vec3{t, -1, 1} : Vec3{t, 1, 1};
                const Vec3 d = frames[f] * local;
                int found = 0;
                for (int g = 0; g < 6; ++g) {
                    if (g == f) continue;
                    const Vec3 in_g = transpose(frames[g]) * d;  // face g's local coordinates (its plane is z = 1)
                    if (std::abs(in_g.z - 1) < 1e-12 && std::abs(in_g.x) <= 1 + 1e-12 && std::abs(in_g.y) <= 1 + 1e-12) ++found;
                }
                EXPECT_EQ(found, 1) << "face " << f << " edge " << e << " point " << k;
            }
}

// Each face's centre direction is its axis.
TEST(CubeFrames, FaceCentresAreTheAxes) {
    const Vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    for (int f = 0; f < 6; ++f) {
        const Vec3 c = standard_face_frame(f) * Vec3{0, 0, 1};
        EXPECT_EQ(c.x, axes[f].x);
        EXPECT_EQ(c.y, axes[f].y);
        EXPECT_EQ(c.z, axes[f].z);
    }
}

}  // namespace
}  // namespace shprobe
