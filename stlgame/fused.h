// One switch for every hand-written CPU kernel of the project (the STL temporal kernels,
// the fused LSTM cell, the fused vehicle step). Each kernel keeps plain tensor-op code as
// the path for other devices and as the reference its tests compare against; a
// ScopedTensorOpFallback forces that path on the calling thread for its lifetime. Kernels
// read the switch when they run forward, so a graph built under the guard keeps its
// behaviour in backward. Header-only and torch-free.
#pragma once

namespace stlgame {

namespace detail {
inline thread_local bool t_tensor_op_fallback = false;
}  // namespace detail

inline bool tensor_op_fallback_forced() { return detail::t_tensor_op_fallback; }

class ScopedTensorOpFallback {
 public:
  ScopedTensorOpFallback() : previous_(detail::t_tensor_op_fallback) {
    detail::t_tensor_op_fallback = true;
  }
  ~ScopedTensorOpFallback() { detail::t_tensor_op_fallback = previous_; }
  ScopedTensorOpFallback(const ScopedTensorOpFallback&) = delete;
  ScopedTensorOpFallback& operator=(const ScopedTensorOpFallback&) = delete;

 private:
  bool previous_;
};

}  // namespace stlgame
