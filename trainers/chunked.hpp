#pragma once
/// Deterministic data-parallel gradients: rows are cut into fixed chunks (never by thread), each
/// chunk's gradient goes into its own buffer, and the buffers are summed in chunk order. So 1 and
/// N threads give bit-identical gradients, and so do R MPI ranks: each computes a contiguous
/// block of the chunks, and the running sum passes from rank to rank in chunk order
/// (Comm::ordered_sum), so every element is the same sequence of float additions.
#include <algorithm>
#include <span>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "trainers/mlp.hpp"

namespace ige::train {

/// fn(chunk, first_row, rows, grad_of_chunk) for each chunk of `chunk_rows` rows of [0, rows);
/// `grad` (zeroed here) gets the ordered sum. With `comm` of R > 1 ranks (a collective: every
/// rank passes the same rows), rank r computes chunks [comm.first(r, C), comm.first(r + 1, C)) and
/// every rank gets the whole sum.
template <class Fn>
void chunked_grad(Executor& exec, int rows, int chunk_rows, std::vector<FloatVec>& bufs,
                  std::span<float> grad, Fn fn, Comm* comm = nullptr) {
  const int chunks = (rows + chunk_rows - 1) / chunk_rows;
  const bool split = comm && comm->size() > 1;
  const int c0 = split ? comm->first(comm->rank(), chunks) : 0;
  const int c1 = split ? comm->first(comm->rank() + 1, chunks) : chunks;
  if (static_cast<int>(bufs.size()) < chunks) bufs.resize(static_cast<size_t>(chunks));
  exec.parallel_for(c1 - c0, 1, [&](int cb, int ce) {
    for (int c = c0 + cb; c < c0 + ce; ++c) {
      auto& b = bufs[static_cast<size_t>(c)];
      b.assign(grad.size(), 0.0f);
      int r0 = c * chunk_rows;
      fn(c, r0, std::min(chunk_rows, rows - r0), std::span<float>(b));
    }
  });
  // The ordered sum, split over parameter ranges (each element still adds chunks in order).
  auto add = [&](std::span<float> acc) {
    exec.parallel_for(static_cast<int>(acc.size()), 4096, [&](int pb, int pe) {
      // chunk by chunk over blocks of 4096 floats that stay in cache: vectorised, and still
      // each element's additions in chunk order
      float* a = acc.data();
      for (int kb = pb; kb < pe; kb += 4096) {
        const int ke = std::min(pe, kb + 4096);
        for (int c = c0; c < c1; ++c) {
          const float* b = bufs[static_cast<size_t>(c)].data();
          for (int k = kb; k < ke; ++k) a[k] += b[k];
        }
      }
    });
  };
  std::fill(grad.begin(), grad.end(), 0.0f);
  if (split) {
    Comm::Kind kind(*comm, "grad");
    comm->ordered_sum(grad, add);
  } else {
    add(grad);
  }
}

/// Fisher-Yates with the given stream.
inline void shuffle_indices(std::vector<int>& idx, Pcg32& rng) {
  for (size_t i = idx.size(); i > 1; --i)
    std::swap(idx[i - 1], idx[rng.below(static_cast<uint32_t>(i))]);
}

}  // namespace ige::train
