// The row kernel's census and non-finite policies.
#include <shprobe/projection.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support.h"

namespace shprobe {
namespace {

Projection run(const test::Image& im, NonFiniteOptions nf, int order = 2) {
    LatLongProjector p(im.width, im.height, order, 0, nf);
    p.project(test::whole_band(im));
    return p.result();
}

TEST(NonFinite, CountedWithTheFirstTexelInScanOrder) {
    test::Image im = test::constant_image(16, 8, 1.0f);
    im.at(9, 3, 2) = std::numeric_limits<float>::quiet_NaN();
    im.at(2, 5, 0) = std::numeric_limits<float>::infinity();
    im.at(4, 3, 1) = -std::numeric_limits<float>::infinity();
    const Projection p = run(im, {NonFinitePolicy::error, 0});
    EXPECT_EQ(p.census.nonfinite, 3u);
    ASSERT_TRUE(p.census.first_nonfinite);
    EXPECT_EQ(p.census.first_nonfinite->x, 4);
    EXPECT_EQ(p.census.first_nonfinite->y, 3);
    EXPECT_EQ(p.census.first_nonfinite->channel, 1);
}

// zero: the bake equals the same map with those texels set to 0.
TEST(NonFinite, ZeroPolicyEqualsZeroedMap) {
    test::Image im = test::constant_image(16, 8, 1.0f);
    test::Image zeroed = im;
    im.at(9, 3, 2) = std::numeric_limits<float>::quiet_NaN();
    im.at(2, 5, 0) = -std::numeric_limits<float>::infinity();
    zeroed.at(9, 3, 2) = 0;
    zeroed.at(2, 5, 0) = 0;
    const Projection a = run(im, {NonFinitePolicy::zero, 0}), b = run(zeroed, {NonFinitePolicy::error, 0});
    EXPECT_EQ(a.coefficients, b.coefficients);
    EXPECT_EQ(a.census.nonfinite, 2u);
}

// clamp=V: +Inf → V, −Inf → −V, NaN → 0.
TEST(NonFinite, ClampPolicyEqualsClampedMap) {
    test::Image im = test::constant_image(16, 8, 1.0f);
    test::Image clamped = im;
    im.at(1, 1, 0) = std::numeric_limits<float>::infinity();
    im.at(2, 2, 1) = -std::numeric_limits<float>::infinity();
    im.at(3, 3, 2) = std::numeric_limits<float>::quiet_NaN();
    clamped.at(1, 1, 0) = 50;
    clamped.at(2, 2, 1) = -50;
    clamped.at(3, 3, 2) = 0;
    const Projection a = run(im, {NonFinitePolicy::clamp, 50}), b = run(clamped, {NonFinitePolicy::error, 0});
    EXPECT_EQ(a.coefficients, b.coefficients);
}

TEST(Census, NegativeTexelsCounted) {
    test::Image im = test::constant_image(16, 8, 1.0f);
    im.at(0, 0, 0) = -1;
    im.at(15, 7, 2) = -0.5f;
    im.at(3, 4, 1) = -1e-30f;
    const Projection p = run(im, {});
    EXPECT_EQ(p.census.negative, 3u);
    EXPECT_EQ(p.census.nonfinite, 0u);
    EXPECT_EQ(p.census.texels, 128u);
}

// A band narrower than the map (an OpenEXR data window) is the map with zeros outside it.
TEST(DataWindow, ColumnsOutsideAreZero) {
    test::Image full = test::constant_image(32, 16, 0.0f);
    test::Image inner = test::constant_image(10, 16, 0.0f);
    for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 10; ++x)
            for (int c = 0; c < 3; ++c) full.at(x + 7, y, c) = inner.at(x, y, c) = float(x + y + c);
    RowBand b = test::whole_band(inner);
    b.first_column = 7;
    b.end_column = 17;
    LatLongProjector p(32, 16, 4, 0);
    p.project(b);
    // The column sums start at a different lane, so the rounding differs in the last bits only.
    const SHCoefficients got = p.result().coefficients, want = run(full, {}, 4).coefficients;
    for (std::size_t i = 0; i < want.values.size(); ++i)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(got.values[i][c], want.values[i][c], 1e-13);
}

// One channel is grey: the same as three equal channels.
TEST(Channels, GreyEqualsThreeEqualChannels) {
    test::Image grey = test::constant_image(20, 10, 0.0f, 1);
    test::Image rgb = test::constant_image(20, 10, 0.0f, 3);
    for (int y = 0; y < 10; ++y)
        for (int x = 0; x < 20; ++x) {
            grey.at(x, y, 0) = float(x * y);
            for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = float(x * y);
        }
    EXPECT_EQ(run(grey, {}).coefficients, run(rgb, {}).coefficients);
}

}  // namespace
}  // namespace shprobe
