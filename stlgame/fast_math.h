// Branch-free exp and log in double precision, within 1 ulp of libm, whose loops
// vectorise; and the GCC multi-versioning attribute that gives hot loops an AVX2/FMA clone.
// Used by the hand-written CPU kernels (the STL temporal kernels, the fused LSTM cell).
// Header-only and torch-free.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace stlgame::fast_math {

// Hot loops get an AVX2/FMA clone besides the baseline x86-64 one the build targets,
// picked when the library loads (GCC function multi-versioning).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define STLGAME_MULTIVERSION __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define STLGAME_MULTIVERSION
#endif

inline double from_bits(uint64_t b) {
  double d;
  std::memcpy(&d, &b, sizeof d);
  return d;
}
inline uint64_t to_bits(double d) {
  uint64_t b;
  std::memcpy(&b, &d, sizeof b);
  return b;
}

// exp(x) for x in [-700, 700], within 1 ulp of std::exp. The linear-domain paths only
// exponentiate numbers in [-kLinearRange - 1, 0], and std::exp (a libm call per element)
// was a fifth of their time: this version has no branches, calls or int64->double
// conversions, so loops over it vectorise. x = n ln2 + r, |r| <= ln2 / 2 (Cody-Waite),
// exp(r) by its Taylor series to degree 13 (truncation < 2e-17), times 2^n built in the
// exponent bits.
inline double fast_exp(double x) {
  const double kLog2e = 1.4426950408889634074;
  const double kLn2Hi = 6.93147180369123816490e-01, kLn2Lo = 1.90821492927058770002e-10;
  const double kShifter = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to integer
  const double t = x * kLog2e + kShifter;
  const double n = t - kShifter;
  const double r = (x - n * kLn2Hi) - n * kLn2Lo;
  double p = 1.0 / 6227020800.0;
  p = p * r + 1.0 / 479001600.0;
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  const uint64_t n_bits = to_bits(t) - to_bits(kShifter);  // n, two's complement
  return p * from_bits((n_bits + 1023) << 52);
}

// log(x) for positive normal x, within 1 ulp of std::log; vectorisable like fast_exp.
// fdlibm's method: x = 2^k m with m in [sqrt(2)/2, sqrt(2)), f = m - 1, s = f / (2 + f),
// log(1 + f) = f - f^2/2 + s (f^2/2 + R(s^2)) with fdlibm's minimax coefficients.
inline double fast_log(double x) {
  const double kLn2Hi = 6.93147180369123816490e-01, kLn2Lo = 1.90821492927058770002e-10;
  const double kLg1 = 6.666666666666735130e-01, kLg2 = 3.999999999940941908e-01,
               kLg3 = 2.857142874366239149e-01, kLg4 = 2.222219843214978396e-01,
               kLg5 = 1.818357216161805012e-01, kLg6 = 1.531383769920937332e-01,
               kLg7 = 1.479819860511658591e-01;
  const uint64_t bits = to_bits(x);
  uint64_t m_bits = (bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL;  // m in [1, 2)
  const uint64_t halve = m_bits > 0x3ff6a09e667f3bcdULL;                     // m > sqrt(2)
  m_bits -= halve << 52;
  // k as a double without an int64 conversion: the biased exponent in a 2^52 mantissa.
  const uint64_t biased = (bits >> 52) + halve;
  const double k = from_bits(biased | 0x4330000000000000ULL) - (4503599627370496.0 + 1023.0);
  const double f = from_bits(m_bits) - 1.0;
  const double s = f / (2.0 + f);
  const double z = s * s, w = z * z;
  const double t1 = w * (kLg2 + w * (kLg4 + w * kLg6));
  const double t2 = z * (kLg1 + w * (kLg3 + w * (kLg5 + w * kLg7)));
  const double hfsq = 0.5 * f * f;
  return k * kLn2Hi - ((hfsq - (s * (hfsq + t1 + t2) + k * kLn2Lo)) - f);
}

// 1 / (1 + exp(-x)) for any finite x (the argument is clamped to fast_exp's range, where
// the result is 0 or 1 to double precision anyway).
inline double sigmoid(double x) {
  x = std::min(std::max(x, -700.0), 700.0);
  return 1.0 / (1.0 + fast_exp(-x));
}

// tanh(x) = 2 sigmoid(2x) - 1 = (1 - e) / (1 + e), e = exp(-2x): absolute error about
// 1e-16 (relative error grows as |x| falls below 1e-8, harmless for the values it feeds).
inline double tanh(double x) {
  x = std::min(std::max(x, -350.0), 350.0);
  const double e = fast_exp(-2.0 * x);
  return (1.0 - e) / (1.0 + e);
}

// Single precision, for float data: 8 lanes per AVX2 vector instead of 4 and a shorter
// polynomial. exp(x) for x in [-87, 87] (Cephes expf: Cody-Waite reduction, degree-7
// polynomial, about 1 ulp).
inline float fast_expf(float x) {
  const float kLog2e = 1.44269504088896341f;
  const float kLn2Hi = 0.693359375f, kLn2Lo = -2.12194440e-4f;
  const float kShifter = 12582912.0f;  // 1.5 * 2^23: adding it rounds to integer
  const float t = x * kLog2e + kShifter;
  const float n = t - kShifter;
  const float r = (x - n * kLn2Hi) - n * kLn2Lo;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  uint32_t t_bits, s_bits;
  std::memcpy(&t_bits, &t, sizeof t);
  std::memcpy(&s_bits, &kShifter, sizeof kShifter);
  const uint32_t scale_bits = ((t_bits - s_bits) + 127u) << 23;  // 2^n
  float scale;
  std::memcpy(&scale, &scale_bits, sizeof scale);
  return p * scale;
}

inline float sigmoid(float x) {
  x = std::min(std::max(x, -87.0f), 87.0f);
  return 1.0f / (1.0f + fast_expf(-x));
}

// tanh in single precision: (1 - e) / (1 + e) with e = exp(-2x), and for |x| < 0.625,
// where that formula cancels, Cephes' odd polynomial; both are computed and one selected,
// so that loops over it stay branch-free. About 2 ulp.
inline float tanh(float x) {
  const float a = std::min(std::max(x, -43.0f), 43.0f);
  const float e = fast_expf(-2.0f * a);
  const float big = (1.0f - e) / (1.0f + e);
  const float z = x * x;
  float p = -5.70498872745e-3f;
  p = p * z + 2.06390887954e-2f;
  p = p * z - 5.37397155531e-2f;
  p = p * z + 1.33314422036e-1f;
  p = p * z - 3.33332819422e-1f;
  const float small = x + x * z * p;
  return std::fabs(x) < 0.625f ? small : big;
}

}  // namespace stlgame::fast_math
