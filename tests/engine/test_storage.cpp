#include <doctest/doctest.h>

#include "engine/world.hpp"
#include "tests/common/helpers.hpp"

namespace {
struct Pos {
  float x = 0, y = 0;
};
struct Vel {
  float dx = 1, dy = 2;
};
struct Tag {
  int32_t v = 7;
};
}  // namespace

using namespace ige;

TEST_CASE("per-env tables hold every env's rows env-major in contiguous, aligned columns") {
  World w(5);
  TableId t = w.create_table<Pos, Vel>("bodies", 3);
  Table& tab = w.table(t);
  CHECK(tab.rows() == 15);
  CHECK(tab.has(component_id<Pos>()));
  CHECK_FALSE(tab.has(component_id<Tag>()));
  auto pos = tab.column<Pos>();
  auto vel = tab.column<Vel>();
  CHECK(pos.size() == 15);
  CHECK(reinterpret_cast<uintptr_t>(pos.data()) % 64 == 0);
  CHECK(vel[14].dx == 1.0f);  // rows start from the component's default value
  CHECK(vel[14].dy == 2.0f);
  // env 2 owns rows 6, 7, 8
  auto slice = tab.env_slice<Pos>(2, 3);
  CHECK(slice.size() == 3);
  CHECK(slice.data() == pos.data() + 6);
  CHECK_ASSERT_FIRES(tab.column<Tag>());
}

TEST_CASE("shared tables are stored once, whatever the env count") {
  World small(1), big(1000);
  TableId a = small.create_shared_table<Tag>("cells", 64);
  TableId b = big.create_shared_table<Tag>("cells", 64);
  CHECK(small.table(a).rows() == 64);
  CHECK(big.table(b).rows() == 64);
  CHECK(big.bytes_per_env() < small.bytes_per_env() / 100);
}

TEST_CASE("the state hash sees every column and only the state") {
  World w1(4), w2(4);
  TableId t1 = w1.create_table<Pos, Vel>("b", 2);
  TableId t2 = w2.create_table<Pos, Vel>("b", 2);
  CHECK(w1.state_hash() == w2.state_hash());
  w1.column<Vel>(t1)[7].dy = 3;
  CHECK(w1.state_hash() != w2.state_hash());
  w2.column<Vel>(t2)[7].dy = 3;
  CHECK(w1.state_hash() == w2.state_hash());
}

TEST_CASE("one env's rows: saved, restored and hashed alone, shared tables left out") {
  World w(4);
  TableId t = w.create_table<Pos, Vel>("bodies", 3);
  TableId s = w.create_shared_table<Tag>("lab", 2);
  for (size_t r = 0; r < 12; ++r) w.column<Pos>(t)[r].x = static_cast<float>(r);
  std::string rows;
  w.save_env(2, rows);
  CHECK(rows.size() == 3 * (sizeof(Pos) + sizeof(Vel)));
  const uint64_t h2 = w.env_hash(2), h1 = w.env_hash(1);
  CHECK(h1 != h2);
  for (size_t r = 0; r < 12; ++r) w.column<Pos>(t)[r].x = -1.0f;  // every env changed
  w.column<Tag>(s)[0].v = 99;
  CHECK(w.env_hash(2) != h2);
  w.load_env(2, rows);
  CHECK(w.env_hash(2) == h2);
  CHECK(w.column<Pos>(t)[6].x == 6.0f);  // env 2's first row back
  CHECK(w.column<Pos>(t)[8].x == 8.0f);
  CHECK(w.column<Pos>(t)[5].x == -1.0f);  // env 1 as it was
  CHECK(w.column<Pos>(t)[9].x == -1.0f);  // env 3 as it was
  CHECK(w.column<Tag>(s)[0].v == 99);     // a shared table is no env's
}
