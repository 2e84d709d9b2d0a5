// Internal: how the projectors add texels up — the compensated sum that adds row results in row
// order, the value a non-finite texel takes under the policy, and the census of what was seen.
#pragma once

#include <shprobe/projection.h>

#include <cmath>

namespace shprobe::detail {

// Neumaier's compensated sum: sum + compensation carries about twice the precision of a double.
struct CompensatedSum {
    double sum = 0, compensation = 0;
    void add(double v) {
        const double t = sum + v;
        if (std::abs(sum) >= std::abs(v))
            compensation += (sum - t) + v;
        else
            compensation += (v - t) + sum;
        sum = t;
    }
    double value() const { return sum + compensation; }
};

// The value a non-finite texel takes: 0 for NaN, and under the zero and error policies (an error
// bake fails anyway); ±clamp_value for an infinity under clamp.
inline float nonfinite_replacement(float v, const NonFiniteOptions& o) {
    if (std::isnan(v) || o.policy != NonFinitePolicy::clamp) return 0.0f;
    const float c = static_cast<float>(o.clamp_value);
    return v > 0 ? c : -c;
}

// Adds the counts of one census to a total, and nothing else (a cube's faces: a face-local first
// non-finite texel means nothing in the total; the bake names it from the face's census).
inline void add_census_counts(TexelCensus& total, const TexelCensus& part) {
    total.texels += part.texels;
    total.nonfinite += part.nonfinite;
    total.negative += part.negative;
}

// Adds one row's census to a band's or a map's total (the first non-finite texel in row order wins).
inline void add_census(TexelCensus& total, const TexelCensus& row) {
    add_census_counts(total, row);
    if (!total.first_nonfinite && row.first_nonfinite) total.first_nonfinite = row.first_nonfinite;
}

}  // namespace shprobe::detail
