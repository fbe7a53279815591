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
#include <utility>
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
  Mat hot_dz;  ///< backward_one_hot: row r = (value[r] - base[group[r], hot[r]]) dz_r of layer 0
};

/// A batch of one-hot rows after normalisation, kept compact: row r is `base` row group[r]
/// (what a 0 normalises to in each column, one row per normaliser statistics) with column
/// hot[r] holding value[r] (what the 1 normalises to), or the base row as it is where hot[r] is
/// -1 (an all-zero observation). Rows x in() floats never exist: a layer-0 product costs
/// rows x out values plus one base row per group.
struct OneHotRows {
  const Mat* base = nullptr;  ///< [groups x in]
  std::span<const int32_t> group, hot;
  std::span<const float> value;
  /// The columns (sorted) where base may be nonzero, or null (any): the others are exactly 0.
  const std::vector<int32_t>* active = nullptr;
  Eigen::Index rows() const { return static_cast<Eigen::Index>(hot.size()); }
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
  /// base * W0 [groups x out of layer 0]: what the rows of each group share in layer 0.
  /// `cols` (sorted; null: all): the columns where base may be nonzero (the others are left out
  /// of the product: exactly zero in base, they add nothing).
  Mat shared_product(const Mat& base, const std::vector<int32_t>* cols = nullptr) const;
  /// w.h[L] = net(x) for the dense rows x stands for; `shared` = shared_product(*x.base). The
  /// same sums as forward() on the dense rows, in another order.
  void forward_one_hot(const OneHotRows& x, const Mat& shared, MlpWork& w) const;
  /// backward() for the last forward_one_hot on `x`, except layer 0's weight rows: `grad` gets
  /// every other parameter's part, `group_dz` ([groups x out of layer 0], row-major) += layer
  /// 0's dz summed over each group's rows, and w.hot_dz keeps each row's share of its hot
  /// column's weight row. The caller completes W0's gradient with add_hot_grad (each chunk's
  /// rows, in chunk order) and add_shared_grad (the groups' sums): W0's block of `grad` is never
  /// touched here, so a chunk's buffer need not hold it.
  void backward_one_hot(const OneHotRows& x, MlpWork& w, const Eigen::Ref<const Mat>& dout,
                        std::span<float> grad, std::span<float> group_dz) const;
  /// grad's W0 rows hot[r] += w.hot_dz row r, in row order (rows with hot -1 add nothing).
  void add_hot_grad(std::span<const int32_t> hot, const MlpWork& w, std::span<float> grad) const;
  /// grad's W0 block += base^T group_dz (with `cols`: its rows `cols` only, as shared_product).
  void add_shared_grad(const Mat& base, std::span<const float> group_dz, std::span<float> grad,
                       const std::vector<int32_t>* cols = nullptr) const;
  /// The floats of W0's block at the start of params() (and of a gradient laid out like it).
  size_t first_weight_floats() const {
    return static_cast<size_t>(sizes_[0]) * static_cast<size_t>(sizes_[1]);
  }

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
  /// Layers from..L of a forward whose layer from-1 output w.h[from] is filled (pre-bias for
  /// from = 1 is not: w.h[1] holds the finished activation).
  void forward_layers(size_t from, MlpWork& w) const;
  /// Backward through layers L..1 (down to dz of layer 0 in w.d[1]), adding their gradients.
  void backward_layers(MlpWork& w, const Eigen::Ref<const Mat>& dout, std::span<float> grad) const;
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
  /// step() on the elements in `ranges` ([begin, end), ascending) only: the others must have a
  /// zero gradient and zero moments now, where step() leaves them as they are anyway.
  void step(std::span<float> params, std::span<const float> grad, float lr,
            std::span<const std::pair<size_t, size_t>> ranges, float beta1 = 0.9f,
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
  /// update() for `rows` one-hot rows given by the column of their 1 (-1: an all-zero row): the
  /// same statistics from each column's count, in O(rows + dim()) instead of O(rows x dim()).
  void update_one_hot(std::span<const int32_t> hot);
  /// What normalize() makes of a 0 (`zero`) and of a 1 (`one`) in each column: a one-hot row's
  /// normalised values.
  void one_hot_values(float clip, std::span<float> zero, std::span<float> one) const;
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
  std::vector<double> batch_mean_, batch_squares_;
  std::vector<int64_t> counts_;
  /// The Chan et al. merge of a batch of `rows` rows with mean batch_mean_ and summed squares
  /// batch_squares_.
  void merge(size_t rows);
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
/// l2_norm of the elements in `ranges` (ascending): the same bits as l2_norm(g) when every
/// other element is zero.
double l2_norm(std::span<const float> g, std::span<const std::pair<size_t, size_t>> ranges);

}  // namespace ige::train
