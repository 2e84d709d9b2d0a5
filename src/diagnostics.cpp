#include <shprobe/diagnostics.h>

#include <shprobe/directions.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <ostream>
#include <vector>

namespace shprobe {

std::ostream& operator<<(std::ostream& os, const ChannelMinimum& m) {
    return os << "ChannelMinimum{" << m.value << " at (" << m.direction.x << ", " << m.direction.y << ", " << m.direction.z << ")}";
}

namespace {

double channel_value(const SHCoefficients& e, std::vector<double>& y, const Vec3& d, int c) {
    eval_basis(e.order, d, y.data());
    double s = 0;
    for (std::size_t i = 0; i < y.size(); ++i) s += e.values[i][static_cast<std::size_t>(c)] * y[i];
    return s;
}

// Two unit vectors orthogonal to n and to each other.
std::pair<Vec3, Vec3> tangent_basis(const Vec3& n) {
    const Vec3 a = std::abs(n.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    Vec3 t{a.y * n.z - a.z * n.y, a.z * n.x - a.x * n.z, a.x * n.y - a.y * n.x};
    t = normalized(t);
    const Vec3 b{n.y * t.z - n.z * t.y, n.z * t.x - n.x * t.z, n.x * t.y - n.y * t.x};
    return {t, b};
}

// The most moves of the pattern search from one candidate.
constexpr int max_search_moves = 1000;

}  // namespace

std::array<ChannelMinimum, 3> minimum_irradiance(const SHCoefficients& irradiance) {
    constexpr int lattice = measurement_direction_count;
    constexpr int candidates = 4;
    std::vector<double> y(static_cast<std::size_t>(coefficient_count(irradiance.order)));
    std::array<ChannelMinimum, 3> out{};
    std::vector<std::pair<double, int>> scan(lattice);
    const std::vector<Vec3> dirs = fibonacci_directions(lattice);
    for (int c = 0; c < 3; ++c) {
        for (int i = 0; i < lattice; ++i) scan[static_cast<std::size_t>(i)] = {channel_value(irradiance, y, dirs[static_cast<std::size_t>(i)], c), i};
        std::partial_sort(scan.begin(), scan.begin() + candidates, scan.end());
        ChannelMinimum best{scan[0].first, dirs[static_cast<std::size_t>(scan[0].second)]};
        for (int k = 0; k < candidates; ++k) {
            Vec3 n = dirs[static_cast<std::size_t>(scan[static_cast<std::size_t>(k)].second)];
            double v = scan[static_cast<std::size_t>(k)].first;
            // Lattice spacing is about √(4π/4096) ≈ 0.055 rad: start the pattern search at that step.
            // The moves are bounded: along a long, nearly flat valley a small step crawls (the 6x8 cross
            // of tests/layout_test.cpp needs ~10⁷ evaluations unbounded, seconds); a minimum is found in
            // far fewer.
            int moves = 0;
            for (double step = 0.06; step > 1e-9 && moves < max_search_moves;) {
                const auto [t, b] = tangent_basis(n);
                bool moved = false;
                for (int dir = 0; dir < 8; ++dir) {
                    const double ang = dir * std::numbers::pi / 4;
                    const double ca = std::cos(ang) * step, sa = std::sin(ang) * step;
                    const Vec3 cand = normalized({n.x + ca * t.x + sa * b.x, n.y + ca * t.y + sa * b.y, n.z + ca * t.z + sa * b.z});
                    const double cv = channel_value(irradiance, y, cand, c);
                    if (cv < v) {
                        v = cv;
                        n = cand;
                        moved = true;
                    }
                }
                if (!moved) step *= 0.5;
                moves += moved ? 1 : 0;
            }
            if (v < best.value) best = {v, n};
        }
        out[static_cast<std::size_t>(c)] = best;
    }
    return out;
}

TruncationEstimate truncation_estimate(const SHCoefficients& radiance, int order) {
    TruncationEstimate t;
    t.order = order;
    t.estimated_from = radiance.order;
    for (int c = 0; c < 3; ++c) {
        // In units of a power of two near the channel's largest coefficient, so that the squares cannot
        // overflow a double whatever the coefficients' scale; a power of two scales exactly, so every
        // bit is the one unscaled arithmetic gives where it does not overflow.
        double largest = 0;
        for (const RGB& v : radiance.values) largest = std::max(largest, std::abs(v[static_cast<std::size_t>(c)]));
        const double unit = largest > 0 && std::isfinite(largest) ? std::ldexp(1.0, std::ilogb(largest)) : 1.0;
        double total = 0, missing = 0, bound = 0;
        for (int l = 0; l <= radiance.order; ++l) {
            double band = 0;
            for (int m = -l; m <= l; ++m) {
                const double x = radiance.at(l, m)[static_cast<std::size_t>(c)] / unit;
                band += x * x;
            }
            const double a = irradiance_factor(l);
            total += a * a * band;
            if (l > order) {
                missing += a * a * band;
                bound += std::abs(a) * std::sqrt((2.0 * l + 1.0) / (4 * std::numbers::pi)) * std::sqrt(band);
            }
        }
        const double mean = std::abs(irradiance_factor(0) * radiance.at(0, 0)[static_cast<std::size_t>(c)] / unit) / std::sqrt(4 * std::numbers::pi);
        t.relative_rms[static_cast<std::size_t>(c)] = total > 0 ? std::sqrt(missing / total) : 0.0;
        t.max_abs_bound[static_cast<std::size_t>(c)] = bound * unit;
        t.relative_max_bound[static_cast<std::size_t>(c)] = mean > 0 ? bound / mean : (bound > 0 ? INFINITY : 0.0);
    }
    return t;
}

}  // namespace shprobe
