#include "core/refine/windowed_sinc.h"

#include <cmath>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"

namespace mmt {
namespace {

constexpr double kPi = 3.14159265358979323846;

// c_i for cut-off angle `theta`, windowed by w.
void Coefficients(const std::vector<double>& w, double theta, std::vector<double>* c) {
  (*c)[0] = w[0] * theta / kPi;
  for (size_t i = 1; i < w.size(); ++i) {
    (*c)[i] =
        2.0 * w[i] * std::sin(static_cast<double>(i) * theta) / (static_cast<double>(i) * kPi);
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
  for (int i = 0; i <= n; ++i) w[i] = 0.54 + 0.46 * std::cos(i * kPi / (n + 1));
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
      double f = w[0] * theta / kPi, df = w[0] / kPi;
      for (int i = 1; i <= n; ++i) {
        f += 2.0 * w[i] * std::sin(i * theta) / (i * kPi) * t[i];
        df += 2.0 * w[i] * std::cos(i * theta) / kPi * t[i];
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
  // Affine: f(0) = sum c_i = 1 exactly.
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

}  // namespace mmt
