#include "trainers/mlp.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include "engine/error.hpp"

namespace ige::train {

Mlp::Mlp(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  IGE_ASSERT(sizes_.size() >= 2, "an MLP needs an input and an output size");
  // Every weight and bias block starts on a 64-byte boundary (16 floats), like the buffer.
  auto pad = [](size_t x) { return (x + 15) / 16 * 16; };
  size_t off = 0;
  for (size_t l = 0; l + 1 < sizes_.size(); ++l) {
    w_off_.push_back(off);
    off = pad(off + static_cast<size_t>(sizes_[l]) * static_cast<size_t>(sizes_[l + 1]));
    b_off_.push_back(off);
    off = pad(off + static_cast<size_t>(sizes_[l + 1]));
  }
  params_.assign(off, 0.0f);
}

ConstMatMap Mlp::weight(size_t l) const {
  return ConstMatMap(params_.data() + w_off_[l], sizes_[l], sizes_[l + 1]);
}
Eigen::Map<const RowVec> Mlp::bias(size_t l) const {
  return Eigen::Map<const RowVec>(params_.data() + b_off_[l], sizes_[l + 1]);
}

void Mlp::init_orthogonal(Pcg32& rng, float hidden_gain, float out_gain) {
  const size_t layers = sizes_.size() - 1;
  for (size_t l = 0; l < layers; ++l) {
    int rows = sizes_[l], cols = sizes_[l + 1];
    int big = std::max(rows, cols), small = std::min(rows, cols);
    Eigen::MatrixXd g(big, small);
    for (int i = 0; i < big; ++i)
      for (int j = 0; j < small; ++j) g(i, j) = rng.normal();
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
    Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
    // Sign fix (as torch.nn.init.orthogonal_): makes Q unique for a given Gaussian draw.
    Eigen::MatrixXd r = qr.matrixQR().topRows(small).triangularView<Eigen::Upper>();
    for (int j = 0; j < small; ++j)
      if (r(j, j) < 0) q.col(j) *= -1;
    float gain = l + 1 == layers ? out_gain : hidden_gain;
    MatMap w(params_.data() + w_off_[l], rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j)
        w(i, j) = gain * static_cast<float>(rows >= cols ? q(i, j) : q(j, i));
    std::fill_n(params_.data() + b_off_[l], cols, 0.0f);
  }
}

bool Mlp::split_input(const Eigen::Ref<const Mat>& x, std::span<const int32_t> group,
                      MlpWork& w) const {
  w.split = false;
  const Eigen::Index n = x.rows(), d = x.cols();
  if (d < kSplitMinInputs || n < 2) return false;
  // Rows of one group are compared with the group's first row (its leader).
  w.row_group.resize(static_cast<size_t>(n));
  w.leaders.clear();
  if (group.empty()) {
    std::fill(w.row_group.begin(), w.row_group.end(), 0);
    w.leaders.push_back(0);
  } else {
    IGE_ASSERT(group.size() == static_cast<size_t>(n), "one group per row");
    for (Eigen::Index r = 0; r < n; ++r) {
      int g = 0;
      const int G = static_cast<int>(w.leaders.size());
      while (g < G && group[static_cast<size_t>(w.leaders[static_cast<size_t>(g)])] !=
                          group[static_cast<size_t>(r)])
        ++g;
      if (g == G) {
        if (G >= kSplitMaxGroups) return false;
        w.leaders.push_back(static_cast<int>(r));
      }
      w.row_group[static_cast<size_t>(r)] = g;
    }
  }
  // OR of the bit differences from the leader: a column is shared only where every row holds
  // the leader's very bits (integer operations, which vectorise).
  w.varies.assign(static_cast<size_t>(d), 0);
  uint32_t* v = w.varies.data();
  for (Eigen::Index r = 0; r < n; ++r) {
    const float* xr = x.row(r).data();  // row-major: each row is contiguous
    const float* x0 =
        x.row(w.leaders[static_cast<size_t>(w.row_group[static_cast<size_t>(r)])]).data();
    if (xr == x0) continue;
    for (Eigen::Index j = 0; j < d; ++j)
      v[j] |= std::bit_cast<uint32_t>(xr[j]) ^ std::bit_cast<uint32_t>(x0[j]);
  }
  w.cols.clear();
  for (Eigen::Index j = 0; j < d; ++j)
    if (v[j]) w.cols.push_back(static_cast<int>(j));
  const Eigen::Index k = static_cast<Eigen::Index>(w.cols.size());
  if (k > d / kSplitMaxShare) return false;
  const Eigen::Index G = static_cast<Eigen::Index>(w.leaders.size());
  w.x0.resize(G, d);
  for (Eigen::Index g = 0; g < G; ++g) w.x0.row(g) = x.row(w.leaders[static_cast<size_t>(g)]);
  w.xs.resize(n, k);
  for (Eigen::Index c = 0; c < k; ++c) {
    const int j = w.cols[static_cast<size_t>(c)];
    w.x0.col(j).setZero();
    w.xs.col(c) = x.col(j);
  }
  w.split_x = x.data(), w.split_rows = n, w.split_cols = d;
  w.split = true;
  return true;
}

void Mlp::gather_split_weights(MlpWork& w) const {
  const ConstMatMap wt = weight(0);
  const Eigen::Index k = static_cast<Eigen::Index>(w.cols.size());
  w.ws.resize(k, sizes_[1]);
  for (Eigen::Index c = 0; c < k; ++c) w.ws.row(c) = wt.row(w.cols[static_cast<size_t>(c)]);
}

void Mlp::forward(const Eigen::Ref<const Mat>& x, MlpWork& w, std::span<const int32_t> group,
                  const MlpWork* split_of_x) const {
  const size_t layers = sizes_.size() - 1;
  w.h.resize(layers + 1);
  if (split_of_x) {
    IGE_ASSERT(split_of_x != &w, "a network's own work is no other's split");
    w.split = split_of_x->split;
    if (w.split) {
      IGE_ASSERT(split_of_x->split_x == x.data() && split_of_x->split_rows == x.rows() &&
                     split_of_x->split_cols == x.cols(),
                 "split_of_x: another input's split");
      w.split_x = x.data(), w.split_rows = x.rows(), w.split_cols = x.cols();
      w.cols = split_of_x->cols;
      w.leaders = split_of_x->leaders;
      w.row_group = split_of_x->row_group;
      w.x0 = split_of_x->x0;
      w.xs = split_of_x->xs;
    }
  } else {
    split_input(x, group, w);
  }
  if (w.split) gather_split_weights(w);
  Mat& out = w.h[1];
  out.resize(x.rows(), sizes_[1]);
  if (w.split) {
    const Mat shared = w.x0 * weight(0);  // one row per group
    out.noalias() = w.xs * w.ws;
    for (Eigen::Index r = 0; r < out.rows(); ++r)
      out.row(r) += shared.row(w.row_group[static_cast<size_t>(r)]);
  } else {
    out.noalias() = x * weight(0);
  }
  out.rowwise() += bias(0);
  if (layers > 1) out = out.array().tanh();
  forward_layers(1, w);
}

void Mlp::forward_layers(size_t from, MlpWork& w) const {
  const size_t layers = sizes_.size() - 1;
  for (size_t l = from; l < layers; ++l) {
    Mat& out = w.h[l + 1];
    out.resize(w.h[l].rows(), sizes_[l + 1]);
    out.noalias() = w.h[l] * weight(l);
    out.rowwise() += bias(l);
    if (l + 1 < layers) out = out.array().tanh();
  }
}

Mat Mlp::shared_product(const Mat& base, const std::vector<int32_t>* active) const {
  IGE_ASSERT(base.cols() == sizes_[0], "shared_product: a base row of another width");
  Mat s(base.rows(), sizes_[1]);
  if (!active) {
    s.noalias() = base * weight(0);
    return s;
  }
  const std::vector<int32_t>& cols = *active;
  const Eigen::Index k = static_cast<Eigen::Index>(cols.size());
  Mat bs(base.rows(), k), ws(k, sizes_[1]);
  const ConstMatMap wt = weight(0);
  for (Eigen::Index c = 0; c < k; ++c) {
    bs.col(c) = base.col(cols[static_cast<size_t>(c)]);
    ws.row(c) = wt.row(cols[static_cast<size_t>(c)]);
  }
  s.noalias() = bs * ws;
  return s;
}

void Mlp::forward_one_hot(const OneHotRows& x, const Mat& shared, MlpWork& w) const {
  const size_t layers = sizes_.size() - 1;
  const Eigen::Index n = x.rows();
  IGE_ASSERT(x.base && x.group.size() == x.hot.size() && x.value.size() == x.hot.size(),
             "forward_one_hot: one group, column and value per row");
  IGE_ASSERT(shared.rows() == x.base->rows() && shared.cols() == sizes_[1],
             "forward_one_hot: shared is not shared_product of this base");
  w.split = false;
  w.h.resize(layers + 1);
  Mat& out = w.h[1];
  out.resize(n, sizes_[1]);
  const ConstMatMap wt = weight(0);
  const Mat& base = *x.base;
  for (Eigen::Index r = 0; r < n; ++r) {
    const size_t u = static_cast<size_t>(r);
    const Eigen::Index g = x.group[u], k = x.hot[u];
    out.row(r) = shared.row(g);
    if (k >= 0) out.row(r) += (x.value[u] - base(g, k)) * wt.row(k);
  }
  out.rowwise() += bias(0);
  if (layers > 1) out = out.array().tanh();
  forward_layers(1, w);
}

void Mlp::backward_layers(MlpWork& w, const Eigen::Ref<const Mat>& dout,
                          std::span<float> grad) const {
  const size_t layers = sizes_.size() - 1;
  w.d.resize(layers + 1);
  w.d[layers] = dout;
  for (size_t l = layers - 1; l > 0; --l) {
    Mat& dz = w.d[l + 1];  // d loss / d pre-activation of layer l's output
    MatMap gw(grad.data() + w_off_[l], sizes_[l], sizes_[l + 1]);
    Eigen::Map<RowVec> gb(grad.data() + b_off_[l], sizes_[l + 1]);
    gw.noalias() += w.h[l].transpose() * dz;
    gb += dz.colwise().sum();
    Mat& dh = w.d[l];
    dh.resize(dz.rows(), sizes_[l]);
    dh.noalias() = dz * weight(l).transpose();
    dh.array() *= 1.0f - w.h[l].array().square();  // tanh' = 1 - tanh^2
  }
}

void Mlp::backward_one_hot(const OneHotRows& x, MlpWork& w, const Eigen::Ref<const Mat>& dout,
                           std::span<float> grad, std::span<float> group_dz) const {
  backward_layers(w, dout, grad);
  const Mat& dz = w.d[1];
  const Eigen::Index h = sizes_[1];
  IGE_ASSERT(group_dz.size() == static_cast<size_t>(x.base->rows() * h),
             "backward_one_hot: group_dz holds groups x out of layer 0");
  Eigen::Map<RowVec> gb(grad.data() + b_off_[0], h);
  gb += dz.colwise().sum();
  MatMap gsum(group_dz.data(), x.base->rows(), h);
  w.hot_dz.resize(dz.rows(), h);
  const Mat& base = *x.base;
  for (Eigen::Index r = 0; r < dz.rows(); ++r) {
    const size_t u = static_cast<size_t>(r);
    const Eigen::Index g = x.group[u], k = x.hot[u];
    gsum.row(g) += dz.row(r);
    if (k >= 0) w.hot_dz.row(r) = (x.value[u] - base(g, k)) * dz.row(r);
  }
}

void Mlp::add_hot_grad(std::span<const int32_t> hot, const MlpWork& w,
                       std::span<float> grad) const {
  MatMap gw(grad.data() + w_off_[0], sizes_[0], sizes_[1]);
  for (size_t r = 0; r < hot.size(); ++r)
    if (hot[r] >= 0) gw.row(hot[r]) += w.hot_dz.row(static_cast<Eigen::Index>(r));
}

void Mlp::add_shared_grad(const Mat& base, std::span<const float> group_dz, std::span<float> grad,
                          const std::vector<int32_t>* active) const {
  MatMap gw(grad.data() + w_off_[0], sizes_[0], sizes_[1]);
  ConstMatMap gsum(group_dz.data(), base.rows(), sizes_[1]);
  if (!active) {
    gw.noalias() += base.transpose() * gsum;
    return;
  }
  const std::vector<int32_t>& cols = *active;
  const Eigen::Index k = static_cast<Eigen::Index>(cols.size());
  Mat bs(base.rows(), k);
  for (Eigen::Index c = 0; c < k; ++c) bs.col(c) = base.col(cols[static_cast<size_t>(c)]);
  const Mat gs = bs.transpose() * gsum;
  for (Eigen::Index c = 0; c < k; ++c) gw.row(cols[static_cast<size_t>(c)]) += gs.row(c);
}

void Mlp::backward(const Eigen::Ref<const Mat>& x, MlpWork& w, const Eigen::Ref<const Mat>& dout,
                   std::span<float> grad, bool want_dx) const {
  backward_layers(w, dout, grad);
  Mat& dz = w.d[1];  // d loss / d pre-activation of layer 0's output
  MatMap gw(grad.data() + w_off_[0], sizes_[0], sizes_[1]);
  Eigen::Map<RowVec> gb(grad.data() + b_off_[0], sizes_[1]);
  if (w.split) {
    Mat dsum = Mat::Zero(w.x0.rows(), dz.cols());  // dz summed over each group's rows
    for (Eigen::Index r = 0; r < dz.rows(); ++r)
      dsum.row(w.row_group[static_cast<size_t>(r)]) += dz.row(r);
    gw.noalias() += w.x0.transpose() * dsum;  // the shared columns (x0 is 0 in the others)
    const Mat gs = w.xs.transpose() * dz;
    for (size_t c = 0; c < w.cols.size(); ++c)
      gw.row(w.cols[c]) += gs.row(static_cast<Eigen::Index>(c));
  } else {
    gw.noalias() += x.transpose() * dz;
  }
  gb += dz.colwise().sum();
  if (want_dx) {
    w.dx.resize(dz.rows(), sizes_[0]);
    w.dx.noalias() = dz * weight(0).transpose();
  }
}

void Adam::step(std::span<float> p, std::span<const float> g, float lr, float b1, float b2) {
  const std::pair<size_t, size_t> all[1] = {{0, p.size()}};
  step(p, g, lr, all, b1, b2);
}

void Adam::step(std::span<float> p, std::span<const float> g, float lr,
                std::span<const std::pair<size_t, size_t>> ranges, float b1, float b2) {
  ++t_;
  const float c1 = 1.0f - std::pow(b1, static_cast<float>(t_));
  const float c2 = 1.0f - std::pow(b2, static_cast<float>(t_));
  const float step = lr / c1;
  const float sc2 = std::sqrt(c2);
  // Distinct arrays (restrict) and sqrt without errno (this file's -fno-math-errno): the loop
  // vectorises, with the same IEEE operations per element as one at a time.
  float* __restrict pp = p.data();
  float* __restrict m = m_.data();
  float* __restrict v = v_.data();
  const float* __restrict gg = g.data();
  const float eps = eps_;
  for (const auto& [lo, hi] : ranges) {
    IGE_ASSERT(lo <= hi && hi <= p.size(), "Adam::step: a range past the parameters");
    for (size_t i = lo; i < hi; ++i) {
      m[i] = b1 * m[i] + (1 - b1) * gg[i];
      v[i] = b2 * v[i] + (1 - b2) * gg[i] * gg[i];
      pp[i] -= step * m[i] / (std::sqrt(v[i]) / sc2 + eps);
    }
  }
}

void RunningMeanStd::update(std::span<const float> x, size_t rows) {
  const size_t d = dim();
  if (rows == 0 || d == 0) return;
  batch_mean_.assign(d, 0.0);
  batch_squares_.assign(d, 0.0);
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) batch_mean_[j] += x[r * d + j];
  for (size_t j = 0; j < d; ++j) batch_mean_[j] /= static_cast<double>(rows);
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) {
      double e = x[r * d + j] - batch_mean_[j];
      batch_squares_[j] += e * e;
    }
  merge(rows);
}

void RunningMeanStd::update_one_hot(std::span<const int32_t> hot) {
  const size_t d = dim(), rows = hot.size();
  if (rows == 0 || d == 0) return;
  counts_.assign(d, 0);
  for (int32_t k : hot) {
    IGE_ASSERT(k < static_cast<int32_t>(d), "update_one_hot: a column past dim()");
    if (k >= 0) ++counts_[static_cast<size_t>(k)];
  }
  batch_mean_.resize(d);
  batch_squares_.resize(d);
  const double n = static_cast<double>(rows);
  for (size_t j = 0; j < d; ++j) {
    const double c = static_cast<double>(counts_[j]), m = c / n;
    batch_mean_[j] = m;
    batch_squares_[j] = c * (1 - m) * (1 - m) + (n - c) * m * m;  // c ones and n - c zeros
  }
  merge(rows);
}

void RunningMeanStd::merge(size_t rows) {
  const size_t d = dim();
  const double n = static_cast<double>(rows), tot = count_ + n;
  for (size_t j = 0; j < d; ++j) {
    double bvar = batch_squares_[j] / n, delta = batch_mean_[j] - mean_[j];
    double m2 = var_[j] * count_ + bvar * n + delta * delta * count_ * n / tot;
    mean_[j] += delta * n / tot;
    var_[j] = m2 / tot;
  }
  count_ = tot;
}

void RunningMeanStd::one_hot_values(float clip, std::span<float> zero, std::span<float> one) const {
  const size_t d = dim();
  IGE_ASSERT(zero.size() == d && one.size() == d, "one_hot_values: dim() values each");
  const double c = clip;
  for (size_t j = 0; j < d; ++j) {
    const double sd = std::sqrt(var_[j] + 1e-8);
    zero[j] = static_cast<float>(std::clamp((0.0 - mean_[j]) / sd, -c, c));
    one[j] = static_cast<float>(std::clamp((1.0 - mean_[j]) / sd, -c, c));
  }
}

void RunningMeanStd::normalize(std::span<const float> x, size_t rows, std::span<float> out,
                               float clip) const {
  const size_t d = dim();
  std::vector<double> sd(d);
  for (size_t j = 0; j < d; ++j) sd[j] = std::sqrt(var_[j] + 1e-8);
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) {
      double z = (x[r * d + j] - mean_[j]) / sd[j];
      out[r * d + j] =
          static_cast<float>(std::clamp(z, -static_cast<double>(clip), static_cast<double>(clip)));
    }
}

double l2_norm(std::span<const float> g) {
  const std::pair<size_t, size_t> all[1] = {{0, g.size()}};
  return l2_norm(g, all);
}

double l2_norm(std::span<const float> g, std::span<const std::pair<size_t, size_t>> ranges) {
  double s = 0;
  for (const auto& [lo, hi] : ranges)
    for (size_t i = lo; i < hi; ++i) s += static_cast<double>(g[i]) * g[i];
  return std::sqrt(s);
}

void save_state(ByteWriter& w, const Mlp& m) {
  w.put_span(m.params());
}

void load_state(ByteReader& r, Mlp& m, const char* what) {
  r.get_into(m.params(), what);
}

void save_state(ByteWriter& w, const Adam& a) {
  w.put<int64_t>(a.steps());
  w.put_vec(a.m());
  w.put_vec(a.v());
}

void load_state(ByteReader& r, Adam& a, const char* what) {
  a.set_steps(r.get<int64_t>());
  r.get_into(std::span<float>(a.m()), what);
  r.get_into(std::span<float>(a.v()), what);
}

void save_state(ByteWriter& w, const RunningMeanStd& s) {
  w.put<double>(s.count());
  w.put_vec(s.mean());
  w.put_vec(s.var());
}

void load_state(ByteReader& r, RunningMeanStd& s, const char* what) {
  const auto count = r.get<double>();
  std::vector<double> mean(s.dim()), var(s.dim());
  r.get_into(std::span<double>(mean), what);
  r.get_into(std::span<double>(var), what);
  s.set(std::move(mean), std::move(var), count);
}

}  // namespace ige::train
