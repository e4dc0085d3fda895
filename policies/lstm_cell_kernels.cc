// Compiled with -fno-trapping-math (CMakeLists.txt): otherwise GCC keeps the clamps of
// fast_math::sigmoid/tanh as branches and none of these loops vectorise.
#include "policies/lstm_cell_kernels.h"

#include "stlgame/fast_math.h"

namespace stlgame::policies::kernels {
namespace {

template <typename T>
STLGAME_MULTIVERSION void sigmoid_loop(const T* __restrict in, T* __restrict out, int64_t n) {
  for (int64_t j = 0; j < n; ++j) out[j] = fast_math::sigmoid(in[j]);
}

template <typename T>
STLGAME_MULTIVERSION void tanh_loop(const T* __restrict in, T* __restrict out, int64_t n) {
  for (int64_t j = 0; j < n; ++j) out[j] = fast_math::tanh(in[j]);
}

// One row: c' = f c + i z, t = tanh(c'), h' = o t, from act = [i f z o].
template <typename T>
STLGAME_MULTIVERSION void cell_state_loop(const T* __restrict act, const T* __restrict c,
                                          int64_t hidden, T* __restrict c_next,
                                          T* __restrict tanh_c, T* __restrict h_next) {
  const T* i = act;
  const T* f = act + hidden;
  const T* z = act + 2 * hidden;
  const T* o = act + 3 * hidden;
  for (int64_t j = 0; j < hidden; ++j) {
    const T cn = f[j] * c[j] + i[j] * z[j];
    const T t = fast_math::tanh(cn);
    c_next[j] = cn;
    tanh_c[j] = t;
    h_next[j] = o[j] * t;
  }
}

// One row of the backward pass.
template <typename T>
STLGAME_MULTIVERSION void cell_backward_loop(const T* __restrict act, const T* __restrict c,
                                             const T* __restrict tanh_c, const T* __restrict dh,
                                             const T* __restrict dc_next, int64_t hidden,
                                             T* __restrict dgates, T* __restrict dc) {
  const T* i = act;
  const T* f = act + hidden;
  const T* z = act + 2 * hidden;
  const T* o = act + 3 * hidden;
  T* di = dgates;
  T* df = dgates + hidden;
  T* dz = dgates + 2 * hidden;
  T* d_o = dgates + 3 * hidden;
  for (int64_t j = 0; j < hidden; ++j) {
    const T ij = i[j], fj = f[j], zj = z[j], oj = o[j], t = tanh_c[j], gh = dh[j];
    const T gc = dc_next[j] + gh * oj * (T(1) - t * t);
    di[j] = gc * zj * ij * (T(1) - ij);
    df[j] = gc * c[j] * fj * (T(1) - fj);
    dz[j] = gc * ij * (T(1) - zj * zj);
    d_o[j] = gh * t * oj * (T(1) - oj);
    dc[j] = gc * fj;
  }
}

}  // namespace

template <typename T>
void lstm_cell_forward(const T* gates, const T* c, int64_t n, int64_t hidden, T* act, T* c_next,
                       T* tanh_c, T* h_next) {
  for (int64_t r = 0; r < n; ++r) {
    const T* g = gates + r * 4 * hidden;
    T* a = act + r * 4 * hidden;
    sigmoid_loop(g, a, 2 * hidden);
    tanh_loop(g + 2 * hidden, a + 2 * hidden, hidden);
    sigmoid_loop(g + 3 * hidden, a + 3 * hidden, hidden);
    cell_state_loop(a, c + r * hidden, hidden, c_next + r * hidden, tanh_c + r * hidden,
                    h_next + r * hidden);
  }
}

template <typename T>
void lstm_cell_backward(const T* act, const T* c, const T* tanh_c, const T* dh, const T* dc_next,
                        int64_t n, int64_t hidden, T* dgates, T* dc) {
  for (int64_t r = 0; r < n; ++r) {
    const int64_t o = r * hidden;
    cell_backward_loop(act + 4 * o, c + o, tanh_c + o, dh + o, dc_next + o, hidden, dgates + 4 * o,
                       dc + o);
  }
}

template void lstm_cell_forward<float>(const float*, const float*, int64_t, int64_t, float*, float*,
                                       float*, float*);
template void lstm_cell_forward<double>(const double*, const double*, int64_t, int64_t, double*,
                                        double*, double*, double*);
template void lstm_cell_backward<float>(const float*, const float*, const float*, const float*,
                                        const float*, int64_t, int64_t, float*, float*);
template void lstm_cell_backward<double>(const double*, const double*, const double*, const double*,
                                         const double*, int64_t, int64_t, double*, double*);

}  // namespace stlgame::policies::kernels
