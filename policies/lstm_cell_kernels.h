// The loops of the fused LSTM cell (policies::lstm_cell), on raw row-major arrays: n rows of
// H units, gates [n, 4H] ordered (input, forget, cell, output). Arithmetic in the data's
// precision, with stlgame/fast_math.h's sigmoid and tanh of that precision. Torch-free, so that
// their translation unit compiles in a second with the flags that let the loops vectorise
// (CMakeLists.txt).
#pragma once

#include <cstdint>

namespace stlgame::policies::kernels {

// act = [sigmoid(i), sigmoid(f), tanh(g), sigmoid(o)], c' = f c + i g, t = tanh(c'),
// h' = o t. act is [n, 4H]; c, c_next, tanh_c, h_next are [n, H].
template <typename T>
void lstm_cell_forward(const T* gates, const T* c, int64_t n, int64_t hidden, T* act, T* c_next,
                       T* tanh_c, T* h_next);

// From the saved act, c and tanh_c and the incoming dh, dc_next [n, H]:
// dc' = dc_next + dh o (1 - t^2); dgates [n, 4H] = (dc' g i(1-i), dc' c f(1-f),
// dc' i (1-g^2), dh t o(1-o)); dc = dc' f.
template <typename T>
void lstm_cell_backward(const T* act, const T* c, const T* tanh_c, const T* dh, const T* dc_next,
                        int64_t n, int64_t hidden, T* dgates, T* dc);

}  // namespace stlgame::policies::kernels
