#pragma once
/// Small dense networks on Eigen for batched PPO: an MLP (tanh hidden layers, linear output)
/// whose parameters live in one flat float array (so Adam, gradient sums and norms are one loop),
/// orthogonal initialisation, Adam, and a running mean / variance for normalisation.
///
/// Batches are row-major [rows x features]. Forward and backward work on a caller's workspace,
/// so a fixed set of row chunks can run on any threads and give the same numbers.
#include <Eigen/Dense>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/rng.hpp"
#include "engine/snapshot.hpp"

namespace ige::train {

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatMap = Eigen::Map<Mat>;
using ConstMatMap = Eigen::Map<const Mat>;
using RowVec = Eigen::Matrix<float, 1, Eigen::Dynamic>;
/// Float buffers that Eigen maps: 64-byte aligned, so Eigen takes the same (alignment-dependent)
/// code path for a buffer whichever thread allocated it; results then match across thread counts.
using FloatVec = std::vector<float, Eigen::aligned_allocator<float>>;

/// Activations of one forward pass (h[0] is not stored: the input is the caller's).
struct MlpWork {
  std::vector<Mat> h;  ///< h[l] = output of layer l (l = 1..L), h[L] the network output
  std::vector<Mat> d;  ///< backward scratch
  Mat dx;              ///< gradient with respect to the input (when asked for)
  /// The first layer's split of a wide input (Mlp::kSplitMinInputs): `cols` the columns in
  /// which some row differs from its group's first row (`leaders`; `row_group` each row's
  /// group), `xs` = x[:, cols], `x0` = the leaders' rows with `cols` zeroed (what the rows of a
  /// group share in the other columns), `ws` = W[cols, :]. `split` says it was taken.
  bool split = false;
  std::vector<int> cols, leaders, row_group;
  const float* split_x = nullptr;  ///< the x (data, rows, cols) the split was made of
  Eigen::Index split_rows = 0, split_cols = 0;
  std::vector<uint32_t> varies;
  Mat xs, ws, x0;
};

class Mlp {
 public:
  Mlp() = default;
  /// sizes = {in, hidden..., out}.
  explicit Mlp(std::vector<int> sizes);

  const std::vector<int>& sizes() const { return sizes_; }
  int in() const { return sizes_.front(); }
  int out() const { return sizes_.back(); }
  size_t num_params() const { return params_.size(); }
  std::span<float> params() { return params_; }
  std::span<const float> params() const { return params_; }

  /// Orthogonal weights (QR of a Gaussian matrix) scaled by `hidden_gain` for hidden layers and
  /// `out_gain` for the last; zero biases.
  void init_orthogonal(Pcg32& rng, float hidden_gain, float out_gain);

  /// The first layer of an input at least this wide looks for the columns that hold one value
  /// in every row of x (one-hot grids such as bsuite DeepSea's: all but a few cells, also once
  /// normalised and clipped). When at most in() / kSplitMaxShare columns vary, it computes
  /// x W = x[:, varying] W[varying, :] + x0 W (one row for the constant part) and the gradient
  /// likewise: the same sums in another order, for rows x varying instead of rows x in products.
  /// `group` (optional, one tag per row) says which rows to compare: rows normalised with
  /// different statistics share no constant, so each tag has its own x0 (at most
  /// kSplitMaxGroups tags, else the dense product). The tags only choose the comparison: a
  /// column that differs is always in the varying part, so the result never rests on them.
  static constexpr int kSplitMinInputs = 256;
  static constexpr int kSplitMaxShare = 8;
  static constexpr int kSplitMaxGroups = 64;

  /// w.h[L] = net(x) for x [rows x in].
  /// `split_of_x`: the work of another network's forward on this very x (the actor's, for the
  /// critic), whose split of x is taken instead of looking again (only its weights' rows are
  /// gathered anew; `group` is then unused). It must be of the same x: checked by its data
  /// pointer and shape.
  void forward(const Eigen::Ref<const Mat>& x, MlpWork& w, std::span<const int32_t> group = {},
               const MlpWork* split_of_x = nullptr) const;
  /// Adds d(loss)/d(params) to `grad` (num_params floats) given dout = d(loss)/d(output) of the
  /// last forward on `x`; with `want_dx` also fills w.dx.
  void backward(const Eigen::Ref<const Mat>& x, MlpWork& w, const Eigen::Ref<const Mat>& dout,
                std::span<float> grad, bool want_dx = false) const;

 private:
  ConstMatMap weight(size_t l) const;
  Eigen::Map<const RowVec> bias(size_t l) const;
  /// Fills w's split of x (see kSplitMinInputs); false when x is not worth splitting.
  bool split_input(const Eigen::Ref<const Mat>& x, std::span<const int32_t> group,
                   MlpWork& w) const;
  /// Fills w.ws = W[cols, :] for the split in w.
  void gather_split_weights(MlpWork& w) const;
  std::vector<int> sizes_;
  std::vector<size_t> w_off_, b_off_;
  FloatVec params_;
};

/// Adam (Kingma and Ba 2015) over a flat parameter array.
class Adam {
 public:
  explicit Adam(size_t n = 0, float eps = 1e-5f) : m_(n, 0.0f), v_(n, 0.0f), eps_(eps) {}
  void step(std::span<float> params, std::span<const float> grad, float lr, float beta1 = 0.9f,
            float beta2 = 0.999f);
  int64_t steps() const { return t_; }
  void set_steps(int64_t t) { t_ = t; }
  std::vector<float>& m() { return m_; }
  std::vector<float>& v() { return v_; }
  const std::vector<float>& m() const { return m_; }
  const std::vector<float>& v() const { return v_; }

 private:
  std::vector<float> m_, v_;
  float eps_;
  int64_t t_ = 0;
};

/// Running mean and variance per feature over batches (Chan et al.'s parallel update, in double,
/// in row order: the same batches give the same statistics on any thread count).
class RunningMeanStd {
 public:
  explicit RunningMeanStd(size_t dim = 0) : mean_(dim, 0.0), var_(dim, 1.0) {}
  size_t dim() const { return mean_.size(); }
  /// Adds `rows` rows of `dim()` values (row-major).
  void update(std::span<const float> x, size_t rows);
  /// out = clip((x - mean) / sqrt(var + eps), -clip, clip), row by row.
  void normalize(std::span<const float> x, size_t rows, std::span<float> out, float clip) const;
  const std::vector<double>& mean() const { return mean_; }
  const std::vector<double>& var() const { return var_; }
  double count() const { return count_; }
  void set(std::vector<double> mean, std::vector<double> var, double count) {
    mean_ = std::move(mean), var_ = std::move(var), count_ = count;
  }

 private:
  std::vector<double> mean_, var_;
  double count_ = 1e-4;  // as in the usual implementations: no division by zero at the start
  std::vector<double> bm_, bv_;
};

/// Snapshot pieces for resumable training (engine/snapshot.hpp): the parameters, Adam's moments
/// and step, a normaliser's statistics. A load refuses a state of another shape.
void save_state(ByteWriter& w, const Mlp& m);
void load_state(ByteReader& r, Mlp& m, const char* what);
void save_state(ByteWriter& w, const Adam& a);
void load_state(ByteReader& r, Adam& a, const char* what);
void save_state(ByteWriter& w, const RunningMeanStd& s);
void load_state(ByteReader& r, RunningMeanStd& s, const char* what);

/// sqrt(sum g^2) in index order.
double l2_norm(std::span<const float> g);

}  // namespace ige::train
