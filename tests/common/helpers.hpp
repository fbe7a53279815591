#pragma once
/// Helpers shared by the test binaries.
#include <doctest/doctest.h>

#include <stdexcept>
#include <string>

namespace ige::test {

/// Thrown by the test binaries' IGE_ASSERT handler.
struct AssertFired : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace ige::test

/// Checks that an IGE_ASSERT fires inside `expr`.
#define CHECK_ASSERT_FIRES(expr) CHECK_THROWS_AS(expr, ::ige::test::AssertFired)

/// Element-wise approximate equality of two Eigen objects (or anything with .size() and ()).
#define CHECK_APPROX_EIGEN(a, b, eps)                                        \
  do {                                                                       \
    REQUIRE((a).size() == (b).size());                                       \
    for (Eigen::Index i_ = 0; i_ < (a).size(); ++i_)                         \
      CHECK((a).data()[i_] == doctest::Approx((b).data()[i_]).epsilon(eps)); \
  } while (0)
