#pragma once
/// Deterministic data-parallel gradients: rows are cut into fixed chunks (never by thread), each
/// chunk's gradient goes into its own buffer, and the buffers are summed in chunk order. So 1 and
/// N threads give bit-identical gradients, and so do R MPI ranks: each computes a contiguous
/// block of the chunks, and the running sum passes from rank to rank in chunk order
/// (Comm::ordered_sum), so every element is the same sequence of float additions.
#include <algorithm>
#include <span>
#include <utility>
#include <vector>

#include "engine/comm.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "trainers/mlp.hpp"

namespace ige::train {

/// fn(chunk, first_row, rows, grad_of_chunk) for each chunk of `chunk_rows` rows of [0, rows);
/// `grad` (zeroed here) gets the ordered sum. With `comm` of R > 1 ranks (a collective: every
/// rank passes the same rows), rank r computes chunks [comm.first(r, C), comm.first(r + 1, C)) and
/// every rank gets the whole sum.
///
/// `sparse` (sorted, disjoint [begin, end) ranges of grad) are blocks fn never writes: the chunk
/// buffers keep them zero and the sum leaves them out; instead `sparse_add(acc, c)` adds chunk
/// c's part of them into the running sum, once per chunk in chunk order (after the other blocks'
/// sum). So a wide block that a chunk touches in a few rows (a one-hot input's first weights)
/// costs those rows, not the block, and the sum is still the same on any threads or ranks.
template <class Fn, class SparseAdd>
void chunked_grad(Executor& exec, int rows, int chunk_rows, std::vector<FloatVec>& bufs,
                  std::span<float> grad, Fn fn, Comm* comm,
                  std::span<const std::pair<size_t, size_t>> sparse, SparseAdd sparse_add) {
  const int chunks = (rows + chunk_rows - 1) / chunk_rows;
  const bool split = comm && comm->size() > 1;
  const int c0 = split ? comm->first(comm->rank(), chunks) : 0;
  const int c1 = split ? comm->first(comm->rank() + 1, chunks) : chunks;
  if (static_cast<int>(bufs.size()) < chunks) bufs.resize(static_cast<size_t>(chunks));
  // The dense blocks: grad less the sparse ranges.
  std::vector<std::pair<size_t, size_t>> dense;
  size_t at = 0;
  for (const auto& [b, e] : sparse) {
    IGE_ASSERT(at <= b && b <= e && e <= grad.size(), "chunked_grad: sparse ranges out of order");
    if (at < b) dense.emplace_back(at, b);
    at = e;
  }
  if (at < grad.size()) dense.emplace_back(at, grad.size());
  exec.parallel_for(c1 - c0, 1, [&](int cb, int ce) {
    for (int c = c0 + cb; c < c0 + ce; ++c) {
      auto& b = bufs[static_cast<size_t>(c)];
      if (b.size() != grad.size())
        b.assign(grad.size(), 0.0f);
      else
        for (const auto& [lo, hi] : dense)
          std::fill(b.begin() + static_cast<ptrdiff_t>(lo), b.begin() + static_cast<ptrdiff_t>(hi),
                    0.0f);
      int r0 = c * chunk_rows;
      fn(c, r0, std::min(chunk_rows, rows - r0), std::span<float>(b));
    }
  });
  // The ordered sum, split over parameter ranges (each element still adds chunks in order).
  auto add = [&](std::span<float> acc) {
    for (const auto& [lo, hi] : dense) {
      const int len = static_cast<int>(hi - lo);
      exec.parallel_for(len, 4096, [&](int pb, int pe) {
        // chunk by chunk over blocks of 4096 floats that stay in cache: vectorised, and still
        // each element's additions in chunk order
        float* a = acc.data() + lo;
        for (int kb = pb; kb < pe; kb += 4096) {
          const int ke = std::min(pe, kb + 4096);
          for (int c = c0; c < c1; ++c) {
            const float* b = bufs[static_cast<size_t>(c)].data() + lo;
            for (int k = kb; k < ke; ++k) a[k] += b[k];
          }
        }
      });
    }
    if (!sparse.empty())
      for (int c = c0; c < c1; ++c) sparse_add(acc, c);
  };
  std::fill(grad.begin(), grad.end(), 0.0f);
  if (split) {
    Comm::Kind kind(*comm, "grad");
    comm->ordered_sum(grad, add);
  } else {
    add(grad);
  }
}

/// chunked_grad with every block dense.
template <class Fn>
void chunked_grad(Executor& exec, int rows, int chunk_rows, std::vector<FloatVec>& bufs,
                  std::span<float> grad, Fn fn, Comm* comm = nullptr) {
  chunked_grad(exec, rows, chunk_rows, bufs, grad, fn, comm, {}, [](std::span<float>, int) {});
}

/// Fisher-Yates with the given stream.
inline void shuffle_indices(std::vector<int>& idx, Pcg32& rng) {
  for (size_t i = idx.size(); i > 1; --i)
    std::swap(idx[i - 1], idx[rng.below(static_cast<uint32_t>(i))]);
}

}  // namespace ige::train
