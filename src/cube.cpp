#include <shprobe/cube.h>

#include <shprobe/error.h>

#include "texel_sums.h"
#include "testing.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>

namespace shprobe {

const std::array<const char*, 6> cube_face_names = {"+X", "-X", "+Y", "-Y", "+Z", "-Z"};

namespace {

std::atomic<std::size_t> geometry_table_limit{cube_geometry_table_bytes};

Mat3 from_columns(const Vec3& eu, const Vec3& ev, const Vec3& en) {
    return Mat3{{{eu.x, ev.x, en.x}, {eu.y, ev.y, en.y}, {eu.z, ev.z, en.z}}};
}

double corner_solid_angle(double u, double v) { return std::atan(u * v / std::sqrt(1 + u * u + v * v)); }

}  // namespace

Mat3 standard_face_frame(int face) {
    // OpenGL / KTX: +X (sc, tc) = (−z, −y); −X (z, −y); +Y (x, z); −Y (x, −z); +Z (x, −y); −Z (−x, −y),
    // with u = sc to the right and v = tc down the rows.
    switch (face) {
        case 0: return from_columns({0, 0, -1}, {0, -1, 0}, {1, 0, 0});
        case 1: return from_columns({0, 0, 1}, {0, -1, 0}, {-1, 0, 0});
        case 2: return from_columns({1, 0, 0}, {0, 0, 1}, {0, 1, 0});
        case 3: return from_columns({1, 0, 0}, {0, 0, -1}, {0, -1, 0});
        case 4: return from_columns({1, 0, 0}, {0, -1, 0}, {0, 0, 1});
        case 5: return from_columns({-1, 0, 0}, {0, -1, 0}, {0, 0, -1});
    }
    throw Error(ExitCode::internal, "standard_face_frame: no such face");
}

Mat3 transformed_face_frame(const Mat3& standard, int rotate_cw, bool flip_x, bool flip_y) {
    // Stored = flip(rotate(standard)); R_stored = R_standard · S with S: stored (u, v) → standard (u, v).
    // Turning an image 90° clockwise takes standard (u, v) to stored (−v, u) (v grows downward).
    Mat3 s{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    const Mat3 flip{{{flip_x ? -1.0 : 1.0, 0, 0}, {0, flip_y ? -1.0 : 1.0, 0}, {0, 0, 1}}};
    Mat3 unrotate{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    switch (((rotate_cw % 360) + 360) % 360) {
        case 0: break;
        case 90: unrotate = Mat3{{{0, 1, 0}, {-1, 0, 0}, {0, 0, 1}}}; break;
        case 180: unrotate = Mat3{{{-1, 0, 0}, {0, -1, 0}, {0, 0, 1}}}; break;
        case 270: unrotate = Mat3{{{0, -1, 0}, {1, 0, 0}, {0, 0, 1}}}; break;
        default: throw Error(ExitCode::usage, "face rotation must be 0, 90, 180 or 270 degrees");
    }
    s = unrotate * flip;
    return standard * s;
}

std::vector<double> cube_grid_lines(int size, CubeGrid grid) {
    std::vector<double> u(static_cast<std::size_t>(size) + 1);
    for (int i = 0; i <= size; ++i) {
        if (grid == CubeGrid::cells || size == 1 || i == 0 || i == size)
            u[static_cast<std::size_t>(i)] = grid == CubeGrid::cells ? static_cast<double>(2 * i - size) / size : (i == 0 ? -1.0 : 1.0);
        else
            u[static_cast<std::size_t>(i)] = static_cast<double>(2 * i - 1 - (size - 1)) / (size - 1);
    }
    return u;
}

Vec3 cube_texel_direction(const Mat3& frame, int size, CubeGrid grid, double a, double b) {
    auto centre = [&](double t) {
        if (grid == CubeGrid::cells) return -1 + (2 * t + 1) / size;
        return size == 1 ? 0.0 : -1 + 2 * t / (size - 1);
    };
    return normalized(frame * Vec3{centre(a), centre(b), 1.0});
}

double cube_texel_solid_angle(int size, CubeGrid grid, int a, int b) {
    const std::vector<double> u = cube_grid_lines(size, grid);
    const double u0 = u[static_cast<std::size_t>(a)], u1 = u[static_cast<std::size_t>(a) + 1];
    const double v0 = u[static_cast<std::size_t>(b)], v1 = u[static_cast<std::size_t>(b) + 1];
    return corner_solid_angle(u1, v1) - corner_solid_angle(u0, v1) - corner_solid_angle(u1, v0) + corner_solid_angle(u0, v0);
}

struct CubeProjector::Impl {
    int size, order;
    CubeGrid grid;
    NonFiniteOptions nonfinite;
    std::vector<double> lines;  // grid-line coordinates, shared by u and v
    int ncoef;
    // Fourier coefficients of ∂Y_lm/∂ν along each grid line, packed per line: for l ≥ 1 and every m,
    // [a0, A1, B1, …, A_{l−1}, B_{l−1}]; offset(l, m) locates them.
    std::vector<std::size_t> offset;
    std::vector<double> dft_trig;
    std::size_t per_line = 0;
    std::vector<double> vertical, horizontal;  // (size + 1) · per_line each
    int nmom;                                  // moments per channel: α, cos kα (k < order), sin kα
    std::array<SHRotation, 6> rotations;
    std::array<Mat3, 6> frames;

    struct Face {
        int rows_done = 0;
        bool finished = false;
        std::vector<double> previous;        // texel row j−1 (size · 3)
        std::vector<double> moments;         // per vertical line: 3 · nmom
        std::vector<double> previous_corner; // corner solid-angle function on vertex row j
        std::vector<detail::CompensatedSum> local;   // ncoef · 3, face-local frame
        TexelCensus census;
    };
    std::array<Face, 6> faces;
    std::vector<double> current, row_moments, corner, cosa, sina, alpha, cosb, sinb, beta, trig;
    std::vector<float> cleaned;

    Impl(int f, int k, const std::array<Mat3, 6>& fr, CubeGrid g, NonFiniteOptions nf)
        : size(f), order(k), grid(g), nonfinite(nf), lines(cube_grid_lines(f, g)), ncoef(coefficient_count(k)),
          nmom(2 * std::max(k, 1) - 1),
          rotations{SHRotation(k, fr[0]), SHRotation(k, fr[1]), SHRotation(k, fr[2]), SHRotation(k, fr[3]), SHRotation(k, fr[4]),
                    SHRotation(k, fr[5])},
          frames(fr) {
        const int samples = 2 * std::max(k, 1);
        for (int t = 0; t < samples; ++t) {  // cos, sin of 2π t/M: the DFT's only angles
            const auto [c, sn] = cos_sin_pi_ratio(2LL * t, samples);
            dft_trig.push_back(c);
            dft_trig.push_back(sn);
        }
        offset.assign(static_cast<std::size_t>(ncoef), 0);
        for (int l = 1; l <= order; ++l)
            for (int m = -l; m <= l; ++m) {
                offset[static_cast<std::size_t>(sh_index(l, m))] = per_line;
                per_line += static_cast<std::size_t>(2 * l - 1);
            }
        vertical.assign(static_cast<std::size_t>(size + 1) * per_line, 0.0);
        horizontal.assign(vertical.size(), 0.0);
        for (int i = 0; i <= size; ++i) {
            const double a = lines[static_cast<std::size_t>(i)];
            const double n = std::sqrt(1 + a * a);
            line_coefficients({a / n, 0, 1 / n}, {0, 1, 0}, {1 / n, 0, -a / n}, vertical.data() + static_cast<std::size_t>(i) * per_line);
            line_coefficients({0, a / n, 1 / n}, {1, 0, 0}, {0, 1 / n, -a / n}, horizontal.data() + static_cast<std::size_t>(i) * per_line);
        }
        for (Face& face : faces) {
            face.previous.assign(static_cast<std::size_t>(size) * 3, 0.0);
            face.moments.assign(static_cast<std::size_t>(size + 1) * 3 * static_cast<std::size_t>(nmom), 0.0);
            face.local.assign(static_cast<std::size_t>(ncoef) * 3, {});
        }
        const std::size_t nv = static_cast<std::size_t>(size) + 1;
        current.assign(static_cast<std::size_t>(size) * 3, 0.0);
        row_moments.assign(3 * static_cast<std::size_t>(nmom), 0.0);
        for (auto* v : {&corner, &cosa, &sina, &alpha, &cosb, &sinb, &beta}) v->assign(nv, 0.0);
        trig.assign(2 * static_cast<std::size_t>(std::max(order, 1)), 0.0);
        use_tables = nv <= geometry_table_limit.load() / (3 * sizeof(double)) / nv;  // 24 nv² bytes, no overflow
    }

    // The great circle d(α) = cos α p + sin α q, with unit normal `normal` (toward growing u or v):
    // g(α) = ∂Y_lm/∂normal at d(α), a trigonometric polynomial of degree l − 1, from M = 2K samples.
    void line_coefficients(const Vec3& p, const Vec3& q, const Vec3& normal, double* out) const {
        const int samples = 2 * std::max(order, 1);
        std::vector<double> g(static_cast<std::size_t>(ncoef));
        for (int s = 0; s < samples; ++s) {
            const auto [c, sn] = cos_sin_pi_ratio(2LL * s, samples);  // α_s = 2π s/M
            const Vec3 d{c * p.x + sn * q.x, c * p.y + sn * q.y, c * p.z + sn * q.z};
            eval_basis_derivative(order, d, normal, g.data());
            for (int l = 1; l <= order; ++l)
                for (int m = -l; m <= l; ++m) {
                    double* o = out + offset[static_cast<std::size_t>(sh_index(l, m))];
                    const double v = g[static_cast<std::size_t>(sh_index(l, m))];
                    o[0] += v / samples;
                    for (int k = 1; k < l; ++k) {
                        const std::size_t t = 2 * static_cast<std::size_t>((s * k) % samples);
                        o[2 * k - 1] += 2.0 / samples * v * dft_trig[t];
                        o[2 * k] += 2.0 / samples * v * dft_trig[t + 1];
                    }
                }
        }
    }

    // Σ_w G(α) over one line's moments, added to `local` (face-local coefficients).
    void contract(const double* coeff, const double* moments, std::vector<detail::CompensatedSum>& local) const {
        for (int l = 1; l <= order; ++l) {
            const double scale = -1.0 / (l * (l + 1.0));
            for (int m = -l; m <= l; ++m) {
                const double* a = coeff + offset[static_cast<std::size_t>(sh_index(l, m))];
                for (int c = 0; c < 3; ++c) {
                    const double* mu = moments + static_cast<std::size_t>(c) * nmom;
                    double s = a[0] * mu[0];
                    for (int k = 1; k < l; ++k) s += (a[2 * k - 1] * mu[k] - a[2 * k] * mu[order - 1 + k]) / k;
                    local[static_cast<std::size_t>(sh_index(l, m)) * 3 + static_cast<std::size_t>(c)].add(scale * s);
                }
            }
        }
    }

    // Adds w · (angle, cos kangle, sin kangle) to the moments of one line.
    void accumulate(double* mom, const double w[3], double c1, double s1, double angle) {
        // trig = [cos k, sin k] for k = 1 … order − 1 by the angle-addition recurrence.
        double ck = c1, sk = s1;
        for (int k = 1; k < order; ++k) {
            trig[static_cast<std::size_t>(2 * k - 2)] = ck;
            trig[static_cast<std::size_t>(2 * k - 1)] = sk;
            const double nc = ck * c1 - sk * s1;
            sk = sk * c1 + ck * s1;
            ck = nc;
        }
        for (int c = 0; c < 3; ++c) {
            if (w[c] == 0) continue;
            double* m = mom + static_cast<std::size_t>(c) * nmom;
            m[0] += w[c] * angle;
            for (int k = 1; k < order; ++k) {
                m[k] += w[c] * trig[static_cast<std::size_t>(2 * k - 1)];
                m[order - 1 + k] += w[c] * trig[static_cast<std::size_t>(2 * k - 2)];
            }
        }
    }

    // Vertex row j lies between texel rows j−1 (`above`) and j (`below`); either may be absent (zeros).
    void vertex_row(Face& face, int j, const double* above, const double* below) {
        // The geometry of vertex row j is the same on every face: faces side by side in a cross
        // arrive row by row, so the last row computed is usually the one needed.
        if (geometry_row != j) compute_geometry(j);
        vertex_row_values(face, j, above, below);
    }

    int geometry_row = -1;
    void compute_geometry(int j) {
        if (use_tables && !alpha_table) fill_tables();
        geometry_row = j;  // last: a throw above leaves nothing half computed
        const std::size_t nv1 = static_cast<std::size_t>(size) + 1, jj = static_cast<std::size_t>(j);
        const double v = lines[jj];
        for (int i = 0; i <= size; ++i) {
            const double u = lines[static_cast<std::size_t>(i)];
            const double r = std::sqrt(1 + u * u + v * v);
            const double nu = std::sqrt(1 + u * u), nv = std::sqrt(1 + v * v);
            const std::size_t ii = static_cast<std::size_t>(i);
            cosa[ii] = nu / r;
            sina[ii] = v / r;
            cosb[ii] = nv / r;
            sinb[ii] = u / r;
            if (use_tables) {
                alpha[ii] = alpha_table[jj * nv1 + ii];
                beta[ii] = beta_table[jj * nv1 + ii];
                corner[ii] = corner_table[jj * nv1 + ii];
            } else {
                alpha[ii] = std::atan2(v, nu);
                beta[ii] = std::atan2(u, nv);
                corner[ii] = std::atan(u * v / r);
            }
        }
    }

    // The arc angles and corner function of every vertex, for all six faces at once: the same
    // expressions as compute_geometry's, evaluated once instead of once per face and vertex row (which
    // makes them a large share of a cube's projection when the faces are read one after another).
    // Row j of each table holds vertex row j: alpha_table[j (F+1) + i] = atan2(u_j, √(1 + u_i²)), and
    // beta(i, j) = atan2(u_i, √(1 + u_j²)) is alpha's (i, j), copied to row-major order so that a row
    // is read in sequence; corner_table holds the corner function at (u_i, u_j). 24 (F+1)² bytes.
    bool use_tables = false;
    std::unique_ptr<double[]> alpha_table, beta_table, corner_table;
    void fill_tables() {
        const std::size_t nv1 = static_cast<std::size_t>(size) + 1;
        // Filled in locals and kept only when complete (an allocation that throws leaves none).
        std::unique_ptr<double[]> alpha_t(new double[nv1 * nv1]), beta_t(new double[nv1 * nv1]), corner_t(new double[nv1 * nv1]);
        double* const at = alpha_t.get();
        double* const bt = beta_t.get();
        double* const ct = corner_t.get();
        for (std::size_t j = 0; j < nv1; ++j) {
            const double v = lines[j];
            for (std::size_t i = 0; i < nv1; ++i) {
                const double u = lines[i];
                const double r = std::sqrt(1 + u * u + v * v);
                const double nu = std::sqrt(1 + u * u);
                at[j * nv1 + i] = std::atan2(v, nu);
                ct[j * nv1 + i] = std::atan(u * v / r);
            }
        }
        constexpr std::size_t tile = 32;  // transposed in tiles: both sides stay in cache
        for (std::size_t j0 = 0; j0 < nv1; j0 += tile)
            for (std::size_t i0 = 0; i0 < nv1; i0 += tile)
                for (std::size_t j = j0; j < std::min(j0 + tile, nv1); ++j)
                    for (std::size_t i = i0; i < std::min(i0 + tile, nv1); ++i) bt[j * nv1 + i] = at[i * nv1 + j];
        alpha_table = std::move(alpha_t);
        beta_table = std::move(beta_t);
        corner_table = std::move(corner_t);
    }

    void vertex_row_values(Face& face, int j, const double* above, const double* below) {
        std::fill(row_moments.begin(), row_moments.end(), 0.0);
        for (int i = 0; i <= size; ++i) {
            double w[3];
            bool any = false;
            for (int c = 0; c < 3; ++c) {
                auto at = [&](const double* row, int col) {
                    return row && col >= 0 && col < size ? row[static_cast<std::size_t>(col) * 3 + static_cast<std::size_t>(c)] : 0.0;
                };
                w[c] = at(above, i - 1) - at(above, i) - at(below, i - 1) + at(below, i);
                any = any || w[c] != 0;
            }
            if (!any) continue;
            const std::size_t ii = static_cast<std::size_t>(i);
            accumulate(face.moments.data() + ii * 3 * static_cast<std::size_t>(nmom), w, cosa[ii], sina[ii], alpha[ii]);
            accumulate(row_moments.data(), w, cosb[ii], sinb[ii], beta[ii]);
        }
        contract(horizontal.data() + static_cast<std::size_t>(j) * per_line, row_moments.data(), face.local);
        // l = 0: texel row j−1 lies between vertex rows j−1 and j.
        if (above && !face.previous_corner.empty()) {
            const double y00 = 0.5 / std::sqrt(std::numbers::pi);
            for (int i = 0; i < size; ++i) {
                const std::size_t ii = static_cast<std::size_t>(i);
                const double omega = corner[ii + 1] - corner[ii] - face.previous_corner[ii + 1] + face.previous_corner[ii];
                for (int c = 0; c < 3; ++c) face.local[static_cast<std::size_t>(c)].add(y00 * omega * above[ii * 3 + static_cast<std::size_t>(c)]);
            }
        }
        face.previous_corner = corner;
    }

    void add_row(int f, const float* texels, int channels, int j) {
        Face& face = faces[static_cast<std::size_t>(f)];
        face.census.texels += static_cast<std::uint64_t>(size);
        for (int i = 0; i < size; ++i)
            for (int c = 0; c < 3; ++c) {
                const int src = channels == 3 ? c : 0;
                float v = texels[static_cast<std::size_t>(i) * channels + static_cast<std::size_t>(src)];
                if (c == 0 || channels == 3) {
                    if (!std::isfinite(v)) {
                        if (!face.census.first_nonfinite) face.census.first_nonfinite = TexelPosition{i, j, src};
                        ++face.census.nonfinite;
                        v = detail::nonfinite_replacement(v, nonfinite);
                    } else if (v < 0) {
                        ++face.census.negative;
                    }
                } else if (!std::isfinite(v)) {
                    v = detail::nonfinite_replacement(v, nonfinite);
                }
                current[static_cast<std::size_t>(i) * 3 + static_cast<std::size_t>(c)] = v;
            }
        vertex_row(face, j, j == 0 ? nullptr : face.previous.data(), current.data());
        std::swap(face.previous, current);
        ++face.rows_done;
        if (face.rows_done == size) {
            vertex_row(face, size, face.previous.data(), nullptr);
            for (int i = 0; i <= size; ++i)
                contract(vertical.data() + static_cast<std::size_t>(i) * per_line,
                         face.moments.data() + static_cast<std::size_t>(i) * 3 * static_cast<std::size_t>(nmom), face.local);
            face.finished = true;
        }
    }
};

std::size_t detail::set_cube_geometry_table_limit(std::size_t bytes) { return geometry_table_limit.exchange(bytes); }

CubeProjector::CubeProjector(int face_size, int order, const std::array<Mat3, 6>& frames, CubeGrid grid, NonFiniteOptions nonfinite) {
    if (face_size < 1 || order < 0) throw Error(ExitCode::internal, "CubeProjector: bad size or order");
    impl_ = std::make_unique<Impl>(face_size, order, frames, grid, nonfinite);
}
CubeProjector::~CubeProjector() = default;

void CubeProjector::add_face_rows(int face, const RowBand& band) {
    Impl& s = *impl_;
    if (face < 0 || face >= 6 || band.first_column != 0 || band.end_column != s.size || (band.channels != 1 && band.channels != 3))
        throw Error(ExitCode::internal, "CubeProjector: band does not cover a face row");
    for (int r = 0; r < band.rows; ++r) {
        const int j = band.first_row + r;
        if (j != s.faces[static_cast<std::size_t>(face)].rows_done) throw Error(ExitCode::internal, "CubeProjector: face rows out of order");
        s.add_row(face, band.data + static_cast<std::size_t>(r) * band.row_stride, band.channels, j);
    }
}

const TexelCensus& CubeProjector::face_census(int face) const { return impl_->faces[static_cast<std::size_t>(face)].census; }

Projection CubeProjector::result() {
    Impl& s = *impl_;
    Projection p;
    p.coefficients = SHCoefficients(s.order);
    // Faces are rotated into the canonical frame and added in face order, with compensation.
    std::vector<detail::CompensatedSum> total(static_cast<std::size_t>(s.ncoef) * 3);
    for (int f = 0; f < 6; ++f) {
        Impl::Face& face = s.faces[static_cast<std::size_t>(f)];
        if (!face.finished) throw Error(ExitCode::internal, std::string("CubeProjector: face ") + cube_face_names[static_cast<std::size_t>(f)] + " incomplete");
        SHCoefficients local(s.order);
        for (std::size_t i = 0; i < local.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) local.values[i][c] = face.local[i * 3 + c].value();
        const SHCoefficients world = s.rotations[static_cast<std::size_t>(f)].apply(local);
        for (std::size_t i = 0; i < world.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) total[i * 3 + c].add(world.values[i][c]);
        detail::add_census_counts(p.census, face.census);
    }
    for (std::size_t i = 0; i < p.coefficients.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c) p.coefficients.values[i][c] = total[i * 3 + c].value();
    return p;
}

}  // namespace shprobe
