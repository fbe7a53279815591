#pragma once
/// Systems as free functions over the components they take (Madrona's
/// `ParallelForNode<Ctx, fn, Comps...>`): one call per env,
///
///   void fn(Ctx& ctx, int env, const A& a, B& b, std::span<const C> c, std::span<D> d);
///
/// where a `const T&` / `T&` parameter is the env's row of T (a table with one row per env) and a
/// `std::span<const T>` / `std::span<T>` the env's rows of T (a table with several per env), each
/// in the one table of the World that holds T (World::table_of). The parameter list is the
/// declaration: const parameters are the system's reads, the others its writes, so the two
/// cannot drift apart. What is not a column (an output buffer's tag, a library's state such as
/// physics::BulletState) the caller adds to `opts.reads` / `opts.writes`, and the function
/// reaches it through `ctx`. Every access is still checked while the system runs
/// (engine/access.hpp).
#include <array>
#include <initializer_list>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "engine/schedule.hpp"
#include "engine/world.hpp"

namespace ige {

namespace detail {

// What a parameter type asks for: its component, whether it writes it, and how to fetch it.
template <class P>
struct EnvParam;

template <class T>
struct EnvParam<const T&> {
  using Component = T;
  static constexpr bool kWrites = false;
  static const T& fetch(World& w, TableId t, int env) {
    return std::as_const(w).column<T>(t)[static_cast<size_t>(env)];
  }
  static constexpr bool kOneRow = true;
};
template <class T>
struct EnvParam<T&> {
  using Component = T;
  static constexpr bool kWrites = true;
  static T& fetch(World& w, TableId t, int env) { return w.column<T>(t)[static_cast<size_t>(env)]; }
  static constexpr bool kOneRow = true;
};
template <class T>
struct EnvParam<std::span<const T>> {
  using Component = T;
  static constexpr bool kWrites = false;
  static std::span<const T> fetch(World& w, TableId t, int env) {
    const size_t n = static_cast<size_t>(w.table(t).rows_per_env());
    return std::as_const(w).column<T>(t).subspan(static_cast<size_t>(env) * n, n);
  }
  static constexpr bool kOneRow = false;
};
template <class T>
struct EnvParam<std::span<T>> {
  using Component = T;
  static constexpr bool kWrites = true;
  static std::span<T> fetch(World& w, TableId t, int env) {
    const size_t n = static_cast<size_t>(w.table(t).rows_per_env());
    return w.column<T>(t).subspan(static_cast<size_t>(env) * n, n);
  }
  static constexpr bool kOneRow = false;
};

template <class P>
TableId env_param_table(const World& w) {
  using E = EnvParam<P>;
  const TableId t = w.table_of<typename E::Component>();
  IGE_ASSERT(!E::kOneRow || w.table(t).rows_per_env() == 1,
             "a T& parameter of an env system takes a table with one row per env");
  IGE_ASSERT(!w.table(t).shared(), "an env system's parameters are per-env rows");
  return t;
}

}  // namespace detail

/// How an env system is scheduled, and what it touches beyond its parameters (tags).
struct EnvSystemOptions {
  std::vector<ComponentId> reads = {};
  std::vector<ComponentId> writes = {};
  int grain = 1;  ///< SystemDesc's fields of the same names
  bool balance = false;
  int every = 1;
  int offset = 0;
};

/// The system `name` calling `fn(ctx, env, rows...)` for every env of its range (env-local).
/// `world` and `ctx` must outlive the schedule it goes into.
template <class Ctx, class... Ps>
SystemDesc env_system(World& world, std::string name, void (*fn)(Ctx&, int, Ps...), Ctx& ctx,
                      EnvSystemOptions opts = {}) {
  SystemDesc s;
  s.name = std::move(name);
  s.reads = std::move(opts.reads);
  s.writes = std::move(opts.writes);
  s.grain = opts.grain;
  s.balance = opts.balance;
  s.every = opts.every;
  s.offset = opts.offset;
  (void)std::initializer_list<int>{
      ((detail::EnvParam<Ps>::kWrites ? s.writes : s.reads)
           .push_back(component_id<typename detail::EnvParam<Ps>::Component>()),
       0)...};
  const std::array<TableId, sizeof...(Ps)> tables{detail::env_param_table<Ps>(world)...};
  s.fn = [&world, fn, &ctx, tables](int b, int e) {
    for (int i = b; i < e; ++i) [&]<size_t... K>(std::index_sequence<K...>) {
        fn(ctx, i, detail::EnvParam<Ps>::fetch(world, tables[K], i)...);
      }
    (std::index_sequence_for<Ps...>{});
  };
  return s;
}

}  // namespace ige
