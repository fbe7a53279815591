#include "trainers/mlp.hpp"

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

void Mlp::forward(const Eigen::Ref<const Mat>& x, MlpWork& w) const {
  const size_t layers = sizes_.size() - 1;
  w.h.resize(layers + 1);
  for (size_t l = 0; l < layers; ++l) {
    Mat& out = w.h[l + 1];
    out.resize(x.rows(), sizes_[l + 1]);
    if (l == 0)
      out.noalias() = x * weight(0);
    else
      out.noalias() = w.h[l] * weight(l);
    out.rowwise() += bias(l);
    if (l + 1 < layers) out = out.array().tanh();
  }
}

void Mlp::backward(const Eigen::Ref<const Mat>& x, MlpWork& w, const Eigen::Ref<const Mat>& dout,
                   std::span<float> grad, bool want_dx) const {
  const size_t layers = sizes_.size() - 1;
  w.d.resize(layers + 1);
  w.d[layers] = dout;
  for (size_t l = layers; l-- > 0;) {
    Mat& dz = w.d[l + 1];  // d loss / d pre-activation of layer l's output
    MatMap gw(grad.data() + w_off_[l], sizes_[l], sizes_[l + 1]);
    Eigen::Map<RowVec> gb(grad.data() + b_off_[l], sizes_[l + 1]);
    if (l == 0)
      gw.noalias() += x.transpose() * dz;
    else
      gw.noalias() += w.h[l].transpose() * dz;
    gb += dz.colwise().sum();
    if (l > 0) {
      Mat& dh = w.d[l];
      dh.resize(dz.rows(), sizes_[l]);
      dh.noalias() = dz * weight(l).transpose();
      dh.array() *= 1.0f - w.h[l].array().square();  // tanh' = 1 - tanh^2
    } else if (want_dx) {
      w.dx.resize(dz.rows(), sizes_[0]);
      w.dx.noalias() = dz * weight(0).transpose();
    }
  }
}

void Adam::step(std::span<float> p, std::span<const float> g, float lr, float b1, float b2) {
  ++t_;
  const float c1 = 1.0f - std::pow(b1, static_cast<float>(t_));
  const float c2 = 1.0f - std::pow(b2, static_cast<float>(t_));
  const float step = lr / c1;
  const float sc2 = std::sqrt(c2);
  for (size_t i = 0; i < p.size(); ++i) {
    m_[i] = b1 * m_[i] + (1 - b1) * g[i];
    v_[i] = b2 * v_[i] + (1 - b2) * g[i] * g[i];
    p[i] -= step * m_[i] / (std::sqrt(v_[i]) / sc2 + eps_);
  }
}

void RunningMeanStd::update(std::span<const float> x, size_t rows) {
  const size_t d = dim();
  if (rows == 0 || d == 0) return;
  bm_.assign(d, 0.0);
  bv_.assign(d, 0.0);
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) bm_[j] += x[r * d + j];
  for (size_t j = 0; j < d; ++j) bm_[j] /= static_cast<double>(rows);
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) {
      double e = x[r * d + j] - bm_[j];
      bv_[j] += e * e;
    }
  const double n = static_cast<double>(rows), tot = count_ + n;
  for (size_t j = 0; j < d; ++j) {
    double bvar = bv_[j] / n, delta = bm_[j] - mean_[j];
    double m2 = var_[j] * count_ + bvar * n + delta * delta * count_ * n / tot;
    mean_[j] += delta * n / tot;
    var_[j] = m2 / tot;
  }
  count_ = tot;
}

void RunningMeanStd::normalize(std::span<const float> x, size_t rows, std::span<float> out,
                               float clip) const {
  const size_t d = dim();
  for (size_t r = 0; r < rows; ++r)
    for (size_t j = 0; j < d; ++j) {
      double z = (x[r * d + j] - mean_[j]) / std::sqrt(var_[j] + 1e-8);
      out[r * d + j] =
          static_cast<float>(std::clamp(z, -static_cast<double>(clip), static_cast<double>(clip)));
    }
}

double l2_norm(std::span<const float> g) {
  double s = 0;
  for (float x : g) s += static_cast<double>(x) * x;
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
