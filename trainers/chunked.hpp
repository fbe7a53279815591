#pragma once
/// Deterministic data-parallel gradients: rows are cut into fixed chunks (never by thread), each
/// chunk's gradient goes into its own buffer, and the buffers are summed in chunk order. So 1 and
/// N threads give bit-identical gradients.
#include <algorithm>
#include <span>
#include <vector>

#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "trainers/mlp.hpp"

namespace ige::train {

/// fn(chunk, first_row, rows, grad_of_chunk) for each chunk of `chunk_rows` rows of [0, rows);
/// `grad` (zeroed here) gets the ordered sum.
template <class Fn>
void chunked_grad(Executor& exec, int rows, int chunk_rows, std::vector<FloatVec>& bufs,
                  std::span<float> grad, Fn fn) {
  const int chunks = (rows + chunk_rows - 1) / chunk_rows;
  if (static_cast<int>(bufs.size()) < chunks) bufs.resize(static_cast<size_t>(chunks));
  exec.parallel_for(chunks, 1, [&](int cb, int ce) {
    for (int c = cb; c < ce; ++c) {
      auto& b = bufs[static_cast<size_t>(c)];
      b.assign(grad.size(), 0.0f);
      int r0 = c * chunk_rows;
      fn(c, r0, std::min(chunk_rows, rows - r0), std::span<float>(b));
    }
  });
  // The ordered sum, split over parameter ranges (each element still adds chunks in order).
  exec.parallel_for(static_cast<int>(grad.size()), 4096, [&](int pb, int pe) {
    for (int k = pb; k < pe; ++k) {
      float s = 0;
      for (int c = 0; c < chunks; ++c) s += bufs[static_cast<size_t>(c)][static_cast<size_t>(k)];
      grad[static_cast<size_t>(k)] = s;
    }
  });
}

/// Fisher-Yates with the given stream.
inline void shuffle_indices(std::vector<int>& idx, Pcg32& rng) {
  for (size_t i = idx.size(); i > 1; --i)
    std::swap(idx[i - 1], idx[rng.below(static_cast<uint32_t>(i))]);
}

}  // namespace ige::train
