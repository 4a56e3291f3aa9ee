// The windowed-sinc low-pass filter of Taubin, Zhang and Golub (1996, "Optimal surface
// smoothing as filter design"), the filter vtkWindowedSincPolyDataFilter implements: a
// Chebyshev expansion, of degree N, of the ideal low-pass filter with pass band k_PB, under a
// Hamming window.
#ifndef MMT_CORE_REFINE_WINDOWED_SINC_H_
#define MMT_CORE_REFINE_WINDOWED_SINC_H_

#include <vector>

#include "absl/status/statusor.h"

namespace mmt {

// The filter acts on the spectrum of the umbrella operator K = I - W (W: mean of the
// neighbours), whose eigenvalues k lie in [0, 2]. With M = I - K / 2 (a half step towards the
// mean of the neighbours) and T_i the Chebyshev polynomials, the filtered positions are
//   P = sum_{i=0..N} c_i T_i(M) P0,   T_0(M) P0 = P0, T_1(M) P0 = M P0,
//   T_i(M) P0 = 2 M T_{i-1}(M) P0 - T_{i-2}(M) P0,
// so N iterations cost N applications of M. f(k) = sum c_i T_i(1 - k / 2) is the filter's
// response: c_i = w_i (2 - [i = 0]) sin(i (theta_pb + sigma)) / (i pi) (c_0 = w_0 (theta_pb +
// sigma) / pi), theta_pb = acos(1 - k_pb / 2), w_i = 0.54 + 0.46 cos(i pi / (N + 1)) (Hamming),
// and the offset sigma found (Newton, as VTK) so that f(k_pb) = 1. Unlike VTK, c_0 is then
// corrected so that sum c_i = f(0) = 1 exactly: the filter is affine (translations, and so
// fixed vertices, pass unchanged) whatever the coordinates, which is what VTK approximates by
// normalizing the coordinates into the unit cube first.
//
// `iterations` N >= 1, `pass_band` k_pb in (0, 2). Returns c_0..c_N.
absl::StatusOr<std::vector<double>> WindowedSincCoefficients(int iterations, double pass_band);

// f(k) for the coefficients c: sum c_i cos(i acos(1 - k / 2)), k in [0, 2].
double WindowedSincResponse(const std::vector<double>& c, double k);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_WINDOWED_SINC_H_
