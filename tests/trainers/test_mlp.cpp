// Trainers: the MLP (gradients, the one-hot first layer), orthogonal init, Adam and the
// running normaliser.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "engine/rng.hpp"
#include "trainers/mlp.hpp"

using namespace ige;
using namespace ige::train;

TEST_CASE("MLP backward matches finite differences") {
  Mlp net({3, 5, 4, 2});
  Pcg32 rng = Pcg32::from(1, 2);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat x(4, 3);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  Mat target(4, 2);
  target.setConstant(0.3f);
  auto loss = [&](const Mlp& m) {
    MlpWork w;
    m.forward(x, w);
    return 0.5 * static_cast<double>((w.h.back() - target).squaredNorm());
  };
  MlpWork w;
  net.forward(x, w);
  Mat dout = w.h.back() - target;
  std::vector<float> g(net.num_params(), 0.0f);
  net.backward(x, w, dout, g, true);
  for (size_t k = 0; k < net.num_params(); k += 3) {
    Mlp p = net, m = net;
    p.params()[k] += 1e-3f;
    m.params()[k] -= 1e-3f;
    double num = (loss(p) - loss(m)) / 2e-3;
    CHECK(g[k] == doctest::Approx(num).epsilon(0.02).scale(1.0));
  }
  // Input gradient too (ICM backpropagates through its feature net with it).
  Mat xp = x;
  xp(1, 2) += 1e-3f;
  MlpWork wp;
  net.forward(xp, wp);
  double lp = 0.5 * static_cast<double>((wp.h.back() - target).squaredNorm());
  CHECK(w.dx(1, 2) == doctest::Approx((lp - loss(net)) / 1e-3).epsilon(0.03).scale(1.0));
}

TEST_CASE("a wide one-hot input's split first layer gives the dense layer's output and gradient") {
  // bsuite DeepSea's observation, normalised: every column a constant except one per row, the
  // constants of rows from two rollout steps (two normaliser states) different.
  const int d = 512, rows = 40;
  Mlp net({d, 16, 3});
  Pcg32 rng = Pcg32::from(3, 4);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat shared(2, d);
  for (int i = 0; i < shared.size(); ++i) shared.data()[i] = static_cast<float>(rng.normal());
  Mat x(rows, d);
  std::vector<int32_t> step(rows);
  for (int i = 0; i < rows; ++i) {
    step[static_cast<size_t>(i)] = 7 * (i % 2);
    x.row(i) = shared.row(i % 2);
    x(i, static_cast<int>(rng.next_u32() % 60)) = 5.0f;
  }
  Mat dout(rows, 3);
  for (int i = 0; i < dout.size(); ++i) dout.data()[i] = static_cast<float>(rng.normal());

  MlpWork w;
  net.forward(x, w);  // one group: every column differs somewhere
  CHECK_FALSE(w.split);
  net.forward(x, w, step);
  REQUIRE(w.split);
  CHECK(w.leaders.size() == 2);
  CHECK(w.cols.size() <= 60);
  std::vector<float> g(net.num_params(), 0.0f);
  net.backward(x, w, dout, g, true);
  // The reference: one row at a time takes the dense product (one row is never split).
  std::vector<float> gref(net.num_params(), 0.0f);
  Mat dxref(rows, d);
  for (int i = 0; i < rows; ++i) {
    MlpWork wi;
    Mat xi = x.row(i);
    net.forward(xi, wi);
    CHECK_FALSE(wi.split);
    for (int k = 0; k < 3; ++k) CHECK(w.h.back()(i, k) == doctest::Approx(wi.h.back()(0, k)));
    Mat di = dout.row(i);
    net.backward(xi, wi, di, gref, true);
    dxref.row(i) = wi.dx;
  }
  double worst = 0;
  for (size_t k = 0; k < g.size(); ++k)
    worst = std::max(worst, static_cast<double>(std::abs(g[k] - gref[k])));
  CHECK(worst < 1e-4);
  CHECK((w.dx - dxref).cwiseAbs().maxCoeff() < 1e-4f);

  // A second network on the same x (the critic) takes this split: the same numbers as its own.
  Mlp critic({d, 8, 1});
  critic.init_orthogonal(rng, 1.0f, 1.0f);
  MlpWork wc, wown;
  critic.forward(x, wc, {}, &w);
  critic.forward(x, wown, step);
  REQUIRE(wc.split);
  CHECK(wc.h.back() == wown.h.back());
  Mat dc = Mat::Constant(rows, 1, 0.5f);
  std::vector<float> gc(critic.num_params(), 0.0f), gown(critic.num_params(), 0.0f);
  critic.backward(x, wc, dc, gc);
  critic.backward(x, wown, dc, gown);
  CHECK(gc == gown);

  // Every row the same (DeepSea's reset): nothing varies, the shared part alone.
  Mat same = shared.row(0).replicate(rows, 1);
  net.forward(same, w);
  REQUIRE(w.split);
  CHECK(w.cols.empty());
  MlpWork w1;
  Mat one = same.row(0);
  net.forward(one, w1);
  for (int k = 0; k < 3; ++k) CHECK(w.h.back()(rows - 1, k) == doctest::Approx(w1.h.back()(0, k)));

  // Many varying columns: the dense product.
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  net.forward(x, w);
  CHECK_FALSE(w.split);
}

TEST_CASE("one-hot rows kept as columns give the dense rows' layer output and gradient") {
  // Rows of two normaliser states (two base rows), one column each set to its value, one row
  // all base (hot -1): forward_one_hot / backward_one_hot + add_hot_grad + add_shared_grad
  // against forward / backward on the dense rows they stand for.
  const int d = 300, rows = 37, h = 16;
  Mlp net({d, h, 8, 3});
  Pcg32 rng = Pcg32::from(5, 6);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat base(2, d);
  for (int i = 0; i < base.size(); ++i) base.data()[i] = static_cast<float>(rng.normal());
  std::vector<int32_t> group(rows), hot(rows);
  std::vector<float> value(rows);
  Mat x(rows, d);
  for (int i = 0; i < rows; ++i) {
    const size_t u = static_cast<size_t>(i);
    group[u] = i % 2;
    hot[u] = i == 5 ? -1 : static_cast<int32_t>(rng.next_u32() % d);
    value[u] = static_cast<float>(rng.normal()) + 2.0f;
    x.row(i) = base.row(group[u]);
    if (hot[u] >= 0) x(i, hot[u]) = value[u];
  }
  Mat dout(rows, 3);
  for (int i = 0; i < dout.size(); ++i) dout.data()[i] = static_cast<float>(rng.normal());
  MlpWork wd, wh;
  net.forward(x, wd);
  const OneHotRows oh{&base, group, hot, value};
  net.forward_one_hot(oh, net.shared_product(base), wh);
  CHECK((wh.h.back() - wd.h.back()).cwiseAbs().maxCoeff() < 1e-5f);
  FloatVec gd(net.num_params(), 0.0f), gh(net.num_params(), 0.0f);
  FloatVec gsum(static_cast<size_t>(2 * h), 0.0f);
  net.backward(x, wd, dout, gd);
  net.backward_one_hot(oh, wh, dout, gh, gsum);
  // Layer 0's weights are left to the caller: still zero here.
  const size_t w0 = net.first_weight_floats();
  CHECK(w0 == static_cast<size_t>(d * h));
  CHECK(std::all_of(gh.begin(), gh.begin() + static_cast<ptrdiff_t>(w0),
                    [](float v) { return v == 0.0f; }));
  net.add_hot_grad(hot, wh, gh);
  net.add_shared_grad(base, gsum, gh);
  double worst = 0, scale = 0;
  for (size_t k = 0; k < gd.size(); ++k) {
    worst = std::max(worst, static_cast<double>(std::abs(gd[k] - gh[k])));
    scale = std::max(scale, static_cast<double>(std::abs(gd[k])));
  }
  CHECK(scale > 0.1);
  CHECK(worst < 1e-4);

  // The normaliser: update_one_hot gives update's statistics, one_hot_values normalize's values.
  RunningMeanStd a(static_cast<size_t>(d)), b(static_cast<size_t>(d));
  Mat dense = Mat::Zero(rows, d);
  for (int i = 0; i < rows; ++i)
    if (hot[static_cast<size_t>(i)] >= 0) dense(i, hot[static_cast<size_t>(i)]) = 1.0f;
  for (int rep = 0; rep < 3; ++rep) {
    a.update(std::span<const float>(dense.data(), static_cast<size_t>(dense.size())),
             static_cast<size_t>(rows));
    b.update_one_hot(hot);
  }
  for (int j = 0; j < d; ++j) {
    CHECK(b.mean()[static_cast<size_t>(j)] == doctest::Approx(a.mean()[static_cast<size_t>(j)]));
    CHECK(b.var()[static_cast<size_t>(j)] ==
          doctest::Approx(a.var()[static_cast<size_t>(j)]).epsilon(1e-12));
  }
  FloatVec normed(static_cast<size_t>(dense.size()));
  a.normalize(std::span<const float>(dense.data(), static_cast<size_t>(dense.size())),
              static_cast<size_t>(rows), normed, 5.0f);
  std::vector<float> zero(static_cast<size_t>(d)), one(static_cast<size_t>(d));
  b.one_hot_values(5.0f, zero, one);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < d; ++j) {
      const bool is_hot = hot[static_cast<size_t>(i)] == j;
      CHECK(normed[static_cast<size_t>(i * d + j)] ==
            doctest::Approx(is_hot ? one[static_cast<size_t>(j)] : zero[static_cast<size_t>(j)]));
    }
}

TEST_CASE("orthogonal init gives orthonormal columns scaled by the gain") {
  Mlp net({64, 16});
  Pcg32 rng = Pcg32::from(3, 4);
  net.init_orthogonal(rng, 1.0f, 2.0f);
  ConstMatMap w(net.params().data(), 64, 16);
  Mat wtw = w.transpose() * w;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j)
      CHECK(wtw(i, j) == doctest::Approx(i == j ? 4.0 : 0.0).epsilon(1e-4).scale(1.0));
}

TEST_CASE("Adam minimises a quadratic; RunningMeanStd matches the batch statistics") {
  std::vector<float> p{5.0f, -3.0f}, g(2);
  Adam adam(2);
  for (int i = 0; i < 2000; ++i) {
    g[0] = 2 * (p[0] - 1), g[1] = 2 * (p[1] + 2);
    adam.step(p, g, 0.05f);
  }
  CHECK(p[0] == doctest::Approx(1.0).epsilon(1e-2));
  CHECK(p[1] == doctest::Approx(-2.0).epsilon(1e-2));
  RunningMeanStd rms(2);
  std::vector<float> a{1, 10, 3, 20}, b{5, 30, 7, 40};
  rms.update(a, 2);
  rms.update(b, 2);
  CHECK(rms.mean()[0] == doctest::Approx(4.0).epsilon(1e-3));
  CHECK(rms.mean()[1] == doctest::Approx(25.0).epsilon(1e-3));
  CHECK(rms.var()[0] == doctest::Approx(5.0).epsilon(1e-3));    // var of 1, 3, 5, 7
  CHECK(rms.var()[1] == doctest::Approx(125.0).epsilon(1e-3));  // var of 10 .. 40
}
