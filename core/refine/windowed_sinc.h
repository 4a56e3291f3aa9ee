// The windowed-sinc low-pass filter of Taubin, Zhang and Golub (1996, "Optimal surface
// smoothing as filter design"), the filter vtkWindowedSincPolyDataFilter implements: a
// Chebyshev expansion, of degree N, of the ideal low-pass filter with pass band k_PB, under a
// window (here Kaiser's, VTK's is Hamming's), and the default pass band for N.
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
// sigma) / pi), theta_pb = acos(1 - k_pb / 2), and the offset sigma found (Newton, as VTK) so
// that f(k_pb) = 1. The window is Kaiser's with beta = kSincKaiserBeta,
//   w_i = I_0(beta sqrt(1 - (i / (N + 1))^2)) / I_0(beta),
// whose main lobe is narrower than Hamming's (VTK's): at a given degree the transition from
// pass to stop band is about 30 % narrower, for stop-band ripples of about 3 % instead of
// 0.5 %. Unlike VTK, the c_i are then divided by their sum, so that sum c_i = f(0) = 1: the
// filter is affine (translations, and so fixed vertices, pass unchanged) whatever the
// coordinates, which is what VTK approximates by normalizing the coordinates into the unit
// cube first. (Dividing keeps the stop band at zero; correcting c_0 alone would shift the
// whole response by the pass band's ripple at k = 0, up to 6 %, and so pass that much of the
// staircase.)
//
// `iterations` N >= 1, `pass_band` k_pb in (0, 2). Returns c_0..c_N.
absl::StatusOr<std::vector<double>> WindowedSincCoefficients(int iterations, double pass_band);

inline constexpr double kSincKaiserBeta = 2.0;

// f(k) for the coefficients c: sum c_i cos(i acos(1 - k / 2)), k in [0, 2].
double WindowedSincResponse(const std::vector<double>& c, double k);

// The default pass band for N iterations: the widest one whose filter still stops the voxel
// staircase, f(kSincStopBand) <= kSincStopGain, and never below kSincMinPassBand (at small N
// the transition is too wide for that: then the lowest). On mmt's marching-tetrahedra
// surfaces (edges of about half a voxel) the staircase lies at k of about 0.01-0.1 of the
// umbrella spectrum and shapes of 10 voxels and more below 0.003; 0.02 is the staircase's
// low end. So the filter's stop edge stays where the staircase begins whatever N, and more
// iterations pass more of the shape (N up to 30: 1e-4; 40: 9e-4; 60: 4.5e-3; 100: 9.5e-3).
double DefaultPassBand(int iterations);
inline constexpr double kSincStopBand = 0.02;
inline constexpr double kSincStopGain = 0.1;
inline constexpr double kSincMinPassBand = 1e-4;

}  // namespace mmt

#endif  // MMT_CORE_REFINE_WINDOWED_SINC_H_
