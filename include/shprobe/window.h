// shprobe — ringing windows: band factors w_l that taper the stored coefficients (`--window`).
//
// A truncated SH series of a bright, small light rings: the order-N irradiance overshoots and goes
// negative on the far side. A window multiplies every coefficient of band l by w_l, the radiance and
// the irradiance alike (E_lm = Â_l · w_l L_lm), with w_0 = 1 exactly, so band 0 (the mean) is unchanged
// to the last bit. For stored order N and band l = 0 … N:
//
//   none      w_l = 1.
//   hann=W    w_l = (1 + cos(π l / W)) / 2 for l < W, 0 for l ≥ W. W > 0 is the window's width in bands:
//             the band where it reaches zero. Default W = N + 1 (the first band not stored, so every
//             stored band keeps a non-zero weight).
//   lanczos=W w_l = sinc(π l / W) = sin(π l / W) / (π l / W) for 0 < l < W, w_0 = 1, 0 for l ≥ W; W as
//             for hann, default N + 1.
//   gauss=A   w_l = exp(−A l (l + 1)), A ≥ 0: the heat kernel on the sphere (Y_lm are eigenfunctions of
//             the Laplacian with eigenvalue −l(l+1)), i.e. diffusion for a time A. Default
//             A = ln 2 / (N (N + 1)), which halves the highest stored band (A = 0 for N = 0).
//   sloan     the weakest window of the family
//                 w_l(λ) = 1 / (1 + λ (l (l + 1))²),  λ ≥ 0,
//             that makes the order-N irradiance non-negative in every channel. The family is the exact
//             minimiser, among order-N functions f, of ∫ (f − g)² + λ ∫ (Δf)², g the un-windowed
//             reconstruction (per coefficient: (f_lm − g_lm)² + λ l²(l+1)² f_lm²): the closest function
//             to g with a penalty on its roughness (its Laplacian). Sloan, "Deringing Spherical
//             Harmonics" (SIGGRAPH Asia 2017 Technical Briefs) optimises a window of one parameter
//             subject to the function staying non-negative; the family and the search below are
//             shprobe's own definitions, stated here in full, not a transcription of the paper.
//
// hann and lanczos follow Sloan, "Stupid Spherical Harmonics Tricks" (GDC 2008), whose window width w
// counts bands the same way (w = the number of bands, N + 1, by default).
//
// The sloan search (choose_sloan_window), deterministic, with one λ for all three channels (one
// window keeps the colour of every lobe; a per-channel λ would tint the light):
//   1. If minimum_irradiance of the un-windowed irradiance is ≥ 0 in every channel: λ = 0, nothing
//      changes (already_non_negative).
//   2. If a channel whose minimum is negative has E_00 ≤ 0, no λ helps (as λ → ∞ the irradiance tends
//      to the constant E_00 Y_00, and with E_00 = 0 a function with any other band is negative
//      somewhere): not achieved, λ = 0, the coefficients are left un-windowed.
//   3. Bracket: from λ_0 = 1 / (N (N + 1))² (w_N = ½), halve while the minimum is ≥ 0 or double while it
//      is negative, at most sloan_max_bracket_steps times each way; a bracket [λ_lo: negative, λ_hi:
//      non-negative]. Doubling that never reaches a non-negative minimum: not achieved (as in 2).
//      Halving that never reaches a negative one: λ = the smallest λ tried (λ_0 2^−64; the bound
//      below then does not hold, and the window is w_l = 1 − O(10^−19)).
//   4. Bisect in log λ (geometric midpoints) until λ_hi / λ_lo ≤ 1 + sloan_tolerance; λ = λ_hi.
// So the chosen λ gives a non-negative minimum and some λ_below ≥ λ / (1 + sloan_tolerance) a negative
// one, both as minimum_irradiance finds them. Where the minimum is not monotonic in λ, a weaker non-negative λ may
// exist below the crossing the bisection found; shprobe does not search for it.
//
// Windowing happens after the lights are folded in (it tapers the total SH), and before the
// diagnostics: diagnostics.min_irradiance is the windowed irradiance's. The truncation estimate is
// about the un-windowed projection; window_change gives what the window itself changes, on the same
// scale (see below).
#pragma once

#include <shprobe/diagnostics.h>
#include <shprobe/sh.h>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace shprobe {

enum class WindowKind { none, hann, lanczos, gauss, sloan };
std::string to_string(WindowKind k);
std::optional<WindowKind> parse_window_kind(const std::string& name);

// --window NAME[=VALUE]. The parameter is the width W (hann, lanczos) or A (gauss); none and sloan
// take none. Absent: the default for the order (resolved_window_parameter).
struct WindowOptions {
    WindowKind kind = WindowKind::none;
    std::optional<double> parameter;
    friend bool operator==(const WindowOptions&, const WindowOptions&) = default;
};

// Throws Error(usage) naming --window for a parameter out of range or given to none/sloan.
void validate(const WindowOptions& w);

// The parameter's name in the result ("width", "alpha", "lambda"), "" for none.
std::string window_parameter_name(WindowKind k);

// The parameter a bake of this order uses: the given one, or the default above. 0 for none and sloan.
double resolved_window_parameter(const WindowOptions& w, int order);

// w_0 … w_order of a fixed window (sloan: the family at parameter λ).
std::vector<double> window_factors(WindowKind kind, double parameter, int order);

// Every band l multiplied by factors[l] (band 0 copied untouched).
SHCoefficients apply_window(const SHCoefficients& c, const std::vector<double>& factors);

// The sloan search's constants (see above).
inline constexpr double sloan_tolerance = 1e-6;
inline constexpr int sloan_max_bracket_steps = 64;

struct SloanChoice {
    double lambda = 0;
    double lambda_below = 0;          // the largest λ tried whose minimum was negative (0: none)
    bool achieved = true;             // the windowed irradiance is non-negative
    bool already_non_negative = false;  // step 1: nothing to do
    int evaluations = 0;              // minimum_irradiance calls
    std::string note;                 // one sentence for the result and -v
};

// The search above, for radiance coefficients of order N (irradiance = Â_l · radiance).
SloanChoice choose_sloan_window(const SHCoefficients& radiance);

// What the window changes, on the scale of TruncationEstimate::relative_rms: per channel
//   √(Σ_{l≤N} (1 − w_l)² Â_l² Σ_m L_lm²) / √(Σ_{l≤K} Â_l² Σ_m L_lm²),
// with L the un-windowed projection up to K (`projected`, K ≥ N = factors.size() − 1). Bands are
// orthogonal, so the RMS error of the windowed order-N irradiance against the order-K one is
// √(window² + truncation²) exactly (Parseval).
RGB window_change(const SHCoefficients& projected, const std::vector<double>& factors);

// What a bake records about its window (BakeResult::window, present unless the window is none).
struct WindowReport {
    WindowKind kind = WindowKind::none;
    double parameter = 0;          // W, A or λ as used
    std::vector<double> factors;   // w_0 … w_N
    std::optional<SloanChoice> sloan;
    SHCoefficients radiance, irradiance;  // un-windowed (order N)
    std::array<ChannelMinimum, 3> minimum{};  // of the un-windowed irradiance
    RGB change{};                  // window_change
};

}  // namespace shprobe
