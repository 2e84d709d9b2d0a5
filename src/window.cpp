#include <shprobe/window.h>

#include <shprobe/error.h>
#include <shprobe/options.h>

#include <charconv>
#include <cmath>
#include <numbers>

namespace shprobe {

namespace {

constexpr const char* window_names[] = {"none", "hann", "lanczos", "gauss", "sloan"};

bool non_negative(const std::array<ChannelMinimum, 3>& m) { return m[0].value >= 0 && m[1].value >= 0 && m[2].value >= 0; }


}  // namespace

std::string to_string(WindowKind k) { return window_names[static_cast<int>(k)]; }

std::optional<WindowKind> parse_window_kind(const std::string& name) {
    for (int k = 0; k < 5; ++k)
        if (name == window_names[k]) return static_cast<WindowKind>(k);
    return std::nullopt;
}

std::string window_parameter_name(WindowKind k) {
    switch (k) {
        case WindowKind::hann:
        case WindowKind::lanczos: return "width";
        case WindowKind::gauss: return "alpha";
        case WindowKind::sloan: return "lambda";
        case WindowKind::none: break;
    }
    return "";
}

void validate(const WindowOptions& w) {
    const std::string name = to_string(w.kind);
    if (!w.parameter) return;
    const double v = *w.parameter;
    switch (w.kind) {
        case WindowKind::none:
        case WindowKind::sloan:
            throw_usage(std::string(flag(Option::window)) + ": " + name + " takes no value (" +
                        (w.kind == WindowKind::none ? std::string("it leaves the coefficients as projected") : "it chooses its own strength") + ")");
        case WindowKind::hann:
        case WindowKind::lanczos:
            if (!(std::isfinite(v) && v > 0)) throw_usage(std::string(flag(Option::window)) + ": " + name + "=W: the width W must be a finite number > 0 (in bands), got " + shortest(v));
            return;
        case WindowKind::gauss:
            if (!(std::isfinite(v) && v >= 0)) throw_usage(std::string(flag(Option::window)) + ": gauss=A: A must be a finite number >= 0, got " + shortest(v));
            return;
    }
}

double resolved_window_parameter(const WindowOptions& w, int order) {
    if (w.parameter) return *w.parameter;
    switch (w.kind) {
        case WindowKind::hann:
        case WindowKind::lanczos: return order + 1.0;
        case WindowKind::gauss: return order > 0 ? std::numbers::ln2 / (order * (order + 1.0)) : 0.0;
        case WindowKind::none:
        case WindowKind::sloan: break;
    }
    return 0;
}

std::vector<double> window_factors(WindowKind kind, double p, int order) {
    std::vector<double> w(static_cast<std::size_t>(order) + 1, 1.0);
    for (int l = 1; l <= order; ++l) {
        double& f = w[static_cast<std::size_t>(l)];
        const double x = std::numbers::pi * l / p;
        switch (kind) {
            case WindowKind::none: break;
            case WindowKind::hann: f = l < p ? (1 + std::cos(x)) / 2 : 0.0; break;
            case WindowKind::lanczos: f = l < p ? std::sin(x) / x : 0.0; break;
            case WindowKind::gauss: f = std::exp(-p * l * (l + 1.0)); break;
            case WindowKind::sloan: {
                const double ll = l * (l + 1.0);
                f = 1 / (1 + p * ll * ll);
                break;
            }
        }
    }
    return w;
}

SHCoefficients apply_window(const SHCoefficients& c, const std::vector<double>& factors) {
    SHCoefficients out = c;
    for (int l = 1; l <= c.order; ++l)
        for (int m = -l; m <= l; ++m)
            for (double& v : out.at(l, m)) v *= factors[static_cast<std::size_t>(l)];
    return out;
}

SloanChoice choose_sloan_window(const SHCoefficients& radiance) {
    SloanChoice s;
    const int n = radiance.order;
    auto minimum_at = [&](double lambda) {
        ++s.evaluations;
        return minimum_irradiance(irradiance_from_radiance(apply_window(radiance, window_factors(WindowKind::sloan, lambda, n))));
    };
    const std::array<ChannelMinimum, 3> plain = minimum_at(0);
    if (non_negative(plain)) {
        s.already_non_negative = true;
        s.note = "the un-windowed irradiance is already non-negative: no window applied (lambda 0)";
        return s;
    }
    static const char* channel[] = {"red", "green", "blue"};
    for (std::size_t c = 0; c < 3; ++c)
        if (plain[c].value < 0 && radiance.values[0][c] <= 0) {
            s.achieved = false;
            s.note = std::string("no window makes the irradiance non-negative: the ") + channel[c] + " channel's mean (band 0) is " +
                     (radiance.values[0][c] < 0 ? "negative" : "zero") + "; coefficients left un-windowed";
            return s;
        }
    const double ll = n * (n + 1.0);
    double lo = 0, hi = 0;
    const double start = 1 / (ll * ll);
    if (non_negative(minimum_at(start))) {
        hi = start;
        for (int k = 0; k < sloan_max_bracket_steps; ++k) {
            const double t = hi / 2;
            if (!non_negative(minimum_at(t))) {
                lo = t;
                break;
            }
            hi = t;
        }
    } else {
        lo = start;
        for (int k = 0; k < sloan_max_bracket_steps && hi == 0; ++k) {
            const double t = lo * 2;
            if (non_negative(minimum_at(t)))
                hi = t;
            else
                lo = t;
        }
        if (hi == 0) {
            s.achieved = false;
            s.note = "no window up to lambda " + shortest(lo) + " makes the irradiance non-negative; coefficients left un-windowed";
            return s;
        }
    }
    if (lo > 0)
        while (hi / lo > 1 + sloan_tolerance) {
            const double mid = std::sqrt(lo * hi);
            if (mid <= lo || mid >= hi) break;  // no double between them
            (non_negative(minimum_at(mid)) ? hi : lo) = mid;
        }
    s.lambda = hi;
    s.lambda_below = lo;
    s.note = "the weakest lambda (within a factor 1 + " + shortest(sloan_tolerance) + ") that makes the irradiance non-negative";
    return s;
}

RGB window_change(const SHCoefficients& projected, const std::vector<double>& factors) {
    RGB out{};
    const int n = static_cast<int>(factors.size()) - 1;
    for (std::size_t c = 0; c < 3; ++c) {
        double total = 0, changed = 0;
        for (int l = 0; l <= projected.order; ++l) {
            double band = 0;
            for (int m = -l; m <= l; ++m) band += projected.at(l, m)[c] * projected.at(l, m)[c];
            const double a = irradiance_factor(l);
            total += a * a * band;
            if (l <= n) {
                const double d = 1 - factors[static_cast<std::size_t>(l)];
                changed += d * d * a * a * band;
            }
        }
        out[c] = total > 0 ? std::sqrt(changed / total) : 0.0;
    }
    return out;
}

}  // namespace shprobe
