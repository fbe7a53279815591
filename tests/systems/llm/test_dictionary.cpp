// The SQLite dictionary D: refused files, storing and reloading.
#include <doctest/doctest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/dictionary.hpp"
#include "systems/llm/prefill.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/rating_service.hpp"
#include "systems/llm/reply.hpp"
#include "tests/systems/llm/llm_fixtures.hpp"

using namespace ige;
using namespace ige::llm;
using namespace ige::llm::test;

namespace {
std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void sql(const std::string& path, const char* statement) {
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  REQUIRE(sqlite3_exec(db, statement, nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(db);
}
int user_version(const std::string& path) {
  sqlite3* db = nullptr;
  sqlite3_stmt* st = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  REQUIRE(sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &st, nullptr) == SQLITE_OK);
  REQUIRE(sqlite3_step(st) == SQLITE_ROW);
  int v = sqlite3_column_int(st, 0);
  sqlite3_finalize(st);
  sqlite3_close(db);
  return v;
}
// Opening `path` for writing fails with a UsageError (exit 2: the user gives another file) whose
// message holds `words`, and the file is unchanged.
void refused_untouched(const std::string& path, const std::string& words) {
  const std::string before = file_bytes(path);
  std::string msg;
  try {
    Dictionary d(path);
  } catch (const UsageError& e) {
    msg = e.what();
  }
  CHECK_MESSAGE(msg.find(words) != std::string::npos, msg);
  CHECK(msg.find("left untouched") != std::string::npos);
  CHECK(file_bytes(path) == before);
  CHECK_FALSE(std::filesystem::exists(path + "-wal"));
}
}  // namespace

TEST_CASE("dictionary: a file that is not one, or of a newer schema, is refused and untouched") {
  std::string text = tmp_file("notes.txt");
  std::ofstream(text) << "these are my notes, not a database\n";
  refused_untouched(text, "not an SQLite file");

  std::string other = tmp_file("other.sqlite");
  sql(other, "CREATE TABLE people(name TEXT); INSERT INTO people VALUES('ada')");
  refused_untouched(other, "without a ratings table");

  std::string newer = tmp_file("newer.sqlite");
  { Dictionary d(newer); }
  CHECK(user_version(newer) == Dictionary::kSchemaVersion);
  sql(newer, "PRAGMA journal_mode=DELETE; PRAGMA user_version=7");
  refused_untouched(newer, "newer ige (schema 7");

  // A dictionary from before the version mark (user_version 0) opens and gets the mark.
  std::string old = tmp_file("old.sqlite");
  { Dictionary d(old); }
  sql(old, "PRAGMA user_version=0");
  { Dictionary d(old); }
  CHECK(user_version(old) == Dictionary::kSchemaVersion);
}

TEST_CASE("dictionary: stores, reloads, counts; rejects out-of-range ratings") {
  std::string path = tmp_file("dict.sqlite");
  DictKey key{"deepsea/paper", "abc", "v1"};
  {
    Dictionary d(path);
    d.add_context(key, "system");
    d.insert(key, kDeep, {{5, "s5", {0.0f, 1.0f}}, {9, "s9", {0.5f, 0.25f}}}, "rules", "rules-v1");
    CHECK_THROWS_AS(d.insert(key, kDeep, {{11, "s11", {2.0f, 0.0f}}}, "rules", "rules-v1"),
                    RuntimeFailure);
  }
  Dictionary d(path, true);
  DictStats s = d.stats();
  CHECK(s.states == 2);
  CHECK(s.entries == 4);
  std::map<uint64_t, std::vector<float>> got;
  d.load(key, kDeep, [&](uint64_t k, const std::vector<float>& r) { got[k] = r; });
  CHECK(got.size() == 2);
  CHECK(got[9] == std::vector<float>{0.5f, 0.25f});
  int rows = 0;
  d.dump([&](const DictRow& r) {
    ++rows;
    CHECK(r.backend == "rules");
  });
  CHECK(rows == 4);
  CHECK_THROWS_AS(Dictionary(tmp_file("missing.sqlite"), true), RuntimeFailure);
}

TEST_CASE("dictionary: runs that open one new file at the same moment all open it") {
  // Two connections turning a new file to WAL at once can deadlock in SQLite's locks, which it
  // answers with SQLITE_BUSY at once instead of waiting (the busy handler is skipped); the
  // dictionary must retry, not fail the run ("database is locked").
  int failures = 0;
  std::string first;
  for (int round = 0; round < 40; ++round) {
    char name[32];
    std::snprintf(name, sizeof name, "race%d.sqlite", round);
    const std::string path = tmp_file(name);
    std::vector<std::thread> threads;
    std::atomic<int> ready{0};
    std::mutex m;
    for (int t = 0; t < 6; ++t)
      threads.emplace_back([&] {
        ready.fetch_add(1);
        while (ready.load() < 6) {
        }
        try {
          Dictionary d(path);
          (void)d.stats();
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> g(m);
          ++failures;
          if (first.empty()) first = e.what();
        }
      });
    for (auto& th : threads) th.join();
    for (const char* x : {"", "-wal", "-shm"}) std::filesystem::remove(path + x);
  }
  INFO(first);
  CHECK(failures == 0);
}
