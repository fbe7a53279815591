#pragma once
/// Scene flags as data: one table per scene, each row a flag's name, type, range, default and
/// help, from which the scene's parsing (SceneFlagTable::parse), its help (SceneInfo::flags) and
/// the defaults help shows all come, as trainers/config.cpp's ConfigField table does for the
/// trainer. The defaults themselves are the scene's Config struct's member initialisers: a row
/// names the member it sets and shows that member's value in a default-built Config.
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "scenes/scene_args.hpp"
#include "scenes/scene_info.hpp"

namespace ige {

/// One flag's value read as its type (throw UsageError naming `--flag` and what is allowed).
long long flag_int(const std::string& flag, const std::string& text, long long lo, long long hi);
double flag_double(const std::string& flag, const std::string& text, double lo, double hi);
bool flag_bool(const std::string& flag, const std::string& text);
/// "WIDTHxHEIGHT" within [min_w, max_w] x [min_h, max_h]; `example` is shown in the error.
std::pair<int, int> flag_size(const std::string& flag, const std::string& text, int min_w,
                              int min_h, int max_w, int max_h, const std::string& example);

/// A scene's flags over its `Config` (default-constructible: the defaults). Rows keep their
/// order: help lists them in it, and parse applies them in it.
template <class Config>
class SceneFlagTable {
 public:
  /// Sets the config from the flag's given text, or from nothing (`text` null) when the flag was
  /// not given (most rows then leave the default).
  using Apply = std::function<void(Config&, const std::string* text)>;
  struct Row {
    SceneFlag flag;
    Apply apply;
  };

  /// An INT flag in [lo, hi]; help shows `shown`, or the member's default when empty.
  template <class T>
  SceneFlagTable& integer(std::string name, std::string help, T Config::*member, long long lo,
                          long long hi, std::string shown = "") {
    if (shown.empty()) shown = std::to_string(Config{}.*member);
    return add({name, std::move(help), std::move(shown), "INT"},
               [name, member, lo, hi](Config& c, const std::string* t) {
                 if (t) c.*member = static_cast<T>(flag_int(name, *t, lo, hi));
               });
  }
  /// A FLOAT flag in [lo, hi].
  SceneFlagTable& real(std::string name, std::string help, double Config::*member, double lo,
                       double hi) {
    return add({name, std::move(help), arg_text(Config{}.*member), "FLOAT"},
               [name, member, lo, hi](Config& c, const std::string* t) {
                 if (t) c.*member = flag_double(name, *t, lo, hi);
               });
  }
  /// A BOOL flag (true|false|1|0).
  SceneFlagTable& boolean(std::string name, std::string help, bool Config::*member) {
    return add({name, std::move(help), arg_text(Config{}.*member), "BOOL"},
               [name, member](Config& c, const std::string* t) {
                 if (t) c.*member = flag_bool(name, *t);
               });
  }
  /// A PATH flag; not given, the member is set to `fallback()` (help shows `shown`).
  SceneFlagTable& path(std::string name, std::string help, std::string Config::*member,
                       std::function<std::string()> fallback, std::string shown) {
    return add(
        {name, std::move(help), std::move(shown), "PATH"},
        [member, fallback](Config& c, const std::string* t) { c.*member = t ? *t : fallback(); });
  }
  /// One of `values` ({text, member value}, help's "{a,b}" in their order); a bad value is
  /// "not `noun`" ("an arm model").
  template <class T>
  SceneFlagTable& one_of(std::string name, std::string help, std::string noun, T Config::*member,
                         std::vector<std::pair<std::string, T>> values) {
    std::string type, allowed, shown;
    for (const auto& [text, v] : values) {
      type += (type.empty() ? "{" : ",") + text;
      allowed += (allowed.empty() ? "" : ", ") + text;
      if (v == Config{}.*member && shown.empty()) shown = text;
    }
    return add({name, std::move(help), shown, type + "}"}, [name, member, values, noun, allowed](
                                                               Config& c, const std::string* t) {
      if (!t) return;
      for (const auto& [text, v] : values)
        if (*t == text) {
          c.*member = v;
          return;
        }
      throw UsageError("--" + name + ": '" + *t + "' is not " + noun + "; allowed: " + allowed);
    });
  }
  /// A WxH flag: WIDTHxHEIGHT into two members, within [min_w, max_w] x [min_h, max_h].
  SceneFlagTable& size(std::string name, std::string help, int Config::*width, int Config::*height,
                       int min_w, int min_h, int max_w, int max_h) {
    const Config d;
    const std::string shown = std::to_string(d.*width) + "x" + std::to_string(d.*height);
    return add({name, std::move(help), shown, "WxH"}, [=](Config& c, const std::string* t) {
      if (!t) return;
      const auto [w, h] = flag_size(name, *t, min_w, min_h, max_w, max_h, shown);
      c.*width = w;
      c.*height = h;
    });
  }
  /// Any other flag: its help row and how it applies.
  SceneFlagTable& add(SceneFlag flag, Apply apply) {
    rows_.push_back({std::move(flag), std::move(apply)});
    return *this;
  }

  const std::vector<Row>& rows() const { return rows_; }
  /// The rows as help shows them (SceneInfo::flags).
  std::vector<SceneFlag> flags() const {
    std::vector<SceneFlag> out;
    for (const Row& r : rows_) out.push_back(r.flag);
    return out;
  }
  /// A default Config with every row applied, in order (a flag of `args` that no row names is
  /// the registry's to refuse: check_scene_args).
  Config parse(const SceneArgs& args) const {
    Config c;
    for (const Row& r : rows_) {
      auto it = args.find(r.flag.name);
      r.apply(c, it == args.end() ? nullptr : &it->second);
    }
    return c;
  }

 private:
  std::vector<Row> rows_;
};

}  // namespace ige
