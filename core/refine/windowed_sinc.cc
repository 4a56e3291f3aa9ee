#include "core/refine/windowed_sinc.h"

#include <cmath>
#include <numbers>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"

namespace mmt {
namespace {


// The modified Bessel function I_0(x) = sum_k ((x / 2)^k / k!)^2, x >= 0 (terms fall below
// 1e-17 of the sum within 30 terms for x <= 10).
double BesselI0(double x) {
  const double q = 0.25 * x * x;
  double term = 1, sum = 1;
  for (int k = 1; k < 60 && term > 1e-17 * sum; ++k) {
    term *= q / (static_cast<double>(k) * k);
    sum += term;
  }
  return sum;
}

// c_i for cut-off angle `theta`, windowed by w.
void Coefficients(const std::vector<double>& w, double theta, std::vector<double>* c) {
  (*c)[0] = w[0] * theta / std::numbers::pi;
  for (size_t i = 1; i < w.size(); ++i) {
    (*c)[i] =
        2.0 * w[i] * std::sin(static_cast<double>(i) * theta) / (static_cast<double>(i) * std::numbers::pi);
  }
}

}  // namespace

absl::StatusOr<std::vector<double>> WindowedSincCoefficients(int iterations, double pass_band) {
  if (iterations < 1)
    return absl::InvalidArgumentError("windowed sinc needs at least one iteration");
  if (!(pass_band > 0 && pass_band < 2)) {
    return absl::InvalidArgumentError(absl::StrFormat("pass band %g must be in (0, 2)", pass_band));
  }
  const int n = iterations;
  std::vector<double> w(n + 1), c(n + 1);
  const double i0_beta = BesselI0(kSincKaiserBeta);
  for (int i = 0; i <= n; ++i) {
    const double x = static_cast<double>(i) / (n + 1);
    w[i] = BesselI0(kSincKaiserBeta * std::sqrt(1.0 - x * x)) / i0_beta;
  }
  const double theta_pb = std::acos(1.0 - 0.5 * pass_band);
  // cos(i theta_pb): the Chebyshev polynomials at the pass band's edge.
  std::vector<double> t(n + 1);
  for (int i = 0; i <= n; ++i) t[i] = std::cos(i * theta_pb);
  // Newton on sigma for f(k_pb) = 1 (f is smooth in sigma; from 0 it climbs from about 1/2).
  double sigma = 0;
  if (n > 1) {
    bool done = false;
    for (int step = 0; step < 500 && !done; ++step) {
      const double theta = theta_pb + sigma;
      double f = w[0] * theta / std::numbers::pi, df = w[0] / std::numbers::pi;
      for (int i = 1; i <= n; ++i) {
        f += 2.0 * w[i] * std::sin(i * theta) / (i * std::numbers::pi) * t[i];
        df += 2.0 * w[i] * std::cos(i * theta) / std::numbers::pi * t[i];
      }
      if (std::abs(f - 1.0) < 1e-12) {
        done = true;
      } else if (!(df > 0)) {
        break;
      } else {
        sigma -= (f - 1.0) / df;
      }
    }
    if (!done || !std::isfinite(sigma)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "no windowed-sinc filter of %d iterations has pass band %g", iterations, pass_band));
    }
  }
  Coefficients(w, theta_pb + sigma, &c);
  // Affine: f(0) = sum c_i = 1, by scaling (the stop band stays at zero), then exactly.
  double all = 0;
  for (int i = n; i >= 0; --i) all += c[i];
  if (!(all > 0)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "no windowed-sinc filter of %d iterations has pass band %g", iterations, pass_band));
  }
  for (double& x : c) x /= all;
  double sum = 0;
  for (int i = n; i >= 1; --i) sum += c[i];
  c[0] = 1.0 - sum;
  return c;
}

double WindowedSincResponse(const std::vector<double>& c, double k) {
  const double theta = std::acos(1.0 - 0.5 * k);
  double f = 0;
  for (size_t i = 0; i < c.size(); ++i) f += c[i] * std::cos(static_cast<double>(i) * theta);
  return f;
}

double DefaultPassBand(int iterations) {
  // Whether the filter with pass band k stops the staircase (a filter that cannot be made
  // does not).
  auto stops = [&](double k) {
    const absl::StatusOr<std::vector<double>> c = WindowedSincCoefficients(iterations, k);
    return c.ok() && WindowedSincResponse(*c, kSincStopBand) <= kSincStopGain;
  };
  if (!stops(kSincMinPassBand)) return kSincMinPassBand;
  // Bisection on log k between a pass band that stops the staircase and the stop band itself
  // (which does not): the response at the stop band grows with the pass band.
  double lo = std::log(kSincMinPassBand), hi = std::log(kSincStopBand);
  for (int step = 0; step < 40; ++step) {
    const double mid = 0.5 * (lo + hi);
    (stops(std::exp(mid)) ? lo : hi) = mid;
  }
  return std::exp(lo);
}

}  // namespace mmt
