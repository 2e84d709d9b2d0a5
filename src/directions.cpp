#include <shprobe/directions.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>

namespace shprobe {

std::vector<Vec3> fibonacci_directions(int count) {
    if (count <= 0) return {};
    const double golden_angle = std::numbers::pi * (3.0 - std::sqrt(5.0));
    std::vector<Vec3> dirs(static_cast<std::size_t>(count));
    for (int i = 0; i < count; ++i) {
        const double z = 1.0 - (2.0 * i + 1.0) / count;
        const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
        dirs[static_cast<std::size_t>(i)] = {r * std::cos(golden_angle * i), r * std::sin(golden_angle * i), z};
    }
    return dirs;
}

}  // namespace shprobe
