#include "systems/llm/dictionary.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <map>
#include <thread>

#include "engine/error.hpp"

namespace ige::llm {
namespace {

// How long a statement waits for another connection's lock: SQLite's busy timeout, and the
// retries of exec() where SQLite does not wait.
constexpr std::chrono::milliseconds kBusyWait{10000};

// A prepared statement that finalizes itself.
struct Stmt {
  sqlite3_stmt* s = nullptr;
  Stmt(sqlite3* db, const char* sql, const std::string& path) {
    if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) != SQLITE_OK)
      throw RuntimeFailure("dictionary " + path + ": " + sqlite3_errmsg(db));
  }
  ~Stmt() { sqlite3_finalize(s); }
  void text(int i, const std::string& v) {
    sqlite3_bind_text(s, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  }
  std::string col(int i) const {
    const unsigned char* t = sqlite3_column_text(s, i);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
};

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

Dictionary::Dictionary(const std::string& path, bool read_only) : path_(path) {
  int flags = read_only ? SQLITE_OPEN_READWRITE : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  // Read-only callers still open read-write: reading a WAL database may need to recover the
  // -wal file left by a killed writer.
  if (sqlite3_open_v2(path.c_str(), &db_, flags | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
    std::string msg = db_ ? sqlite3_errmsg(db_) : "cannot open";
    sqlite3_close(db_);
    db_ = nullptr;
    throw RuntimeFailure("--dictionary " + path + ": " + msg);
  }
  sqlite3_busy_timeout(db_, static_cast<int>(kBusyWait.count()));
  try {
    // What the file is, before anything is written to it (setting WAL mode rewrites the header):
    // an empty or new file, a dictionary of this schema or an older one, or something else.
    bool has_ratings = false, has_tables = false;
    int version = 0;
    try {
      Stmt t(db_, "SELECT name FROM sqlite_master WHERE type='table'", path_);
      while (sqlite3_step(t.s) == SQLITE_ROW) {
        has_tables = true;
        has_ratings = has_ratings || t.col(0) == "ratings";
      }
      Stmt v(db_, "PRAGMA user_version", path_);
      if (sqlite3_step(v.s) == SQLITE_ROW) version = sqlite3_column_int(v.s, 0);
    } catch (const RuntimeFailure&) {
      throw UsageError("--dictionary " + path +
                       ": not a rating dictionary (not an SQLite file); left untouched");
    }
    if (has_tables && !has_ratings)
      throw UsageError("--dictionary " + path +
                       ": not a rating dictionary (an SQLite file without a ratings table); "
                       "left untouched");
    if (version > kSchemaVersion)
      throw UsageError("--dictionary " + path + ": written by a newer ige (schema " +
                       std::to_string(version) + ", this build reads up to " +
                       std::to_string(kSchemaVersion) + "); left untouched");
    if (read_only && !has_ratings)
      throw UsageError("--dictionary " + path + ": not a rating dictionary (no ratings table)");
    exec("PRAGMA journal_mode=WAL");
    // NORMAL in WAL mode: a committed transaction survives a killed process (only a power loss
    // could drop the last ones), and commits stay cheap.
    exec("PRAGMA synchronous=NORMAL");
    if (!read_only) {
      exec(
          "CREATE TABLE IF NOT EXISTS ratings("
          "scene TEXT NOT NULL, context TEXT NOT NULL, prompt_version TEXT NOT NULL, "
          "state_key INTEGER NOT NULL, state TEXT NOT NULL, action TEXT NOT NULL, "
          "rating REAL NOT NULL CHECK(rating >= 0 AND rating <= 1), backend TEXT NOT NULL, "
          "model TEXT NOT NULL, created_at TEXT NOT NULL, "
          "PRIMARY KEY(scene, context, prompt_version, state_key, action))");
      exec(
          "CREATE TABLE IF NOT EXISTS contexts(scene TEXT NOT NULL, context TEXT NOT NULL, "
          "prompt_version TEXT NOT NULL, system_prompt TEXT NOT NULL, "
          "PRIMARY KEY(scene, context, prompt_version))");
      // Files from before the version mark (0) have this schema.
      if (version < kSchemaVersion)
        exec(("PRAGMA user_version=" + std::to_string(kSchemaVersion)).c_str());
    }
    Stmt check(db_, "SELECT count(*) FROM ratings", path_);
    sqlite3_step(check.s);
  } catch (const RuntimeFailure&) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  } catch (const UsageError&) {  // the file is not one: the user's to change (exit 2)
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw UsageError("--dictionary " + path + ": not a rating dictionary (no ratings table)");
  }
}

Dictionary::~Dictionary() {
  if (db_) sqlite3_close(db_);
}

void Dictionary::exec(const char* sql) const {
  // SQLite skips the busy handler where waiting could deadlock: two connections turning a new
  // file to WAL at once, say, where one holds a read lock and wants the write lock the other
  // holds. It answers SQLITE_BUSY at once, and the statement can simply be run again (a COMMIT
  // that got BUSY leaves its transaction open, to be committed again). So BUSY is retried for
  // the busy timeout (kBusyWait) before it is an error.
  const auto deadline = std::chrono::steady_clock::now() + kBusyWait;
  auto pause = std::chrono::milliseconds(1);
  for (;;) {
    char* err = nullptr;
    const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
    if (rc == SQLITE_OK) return;
    std::string msg = err ? err : "error";
    sqlite3_free(err);
    if ((rc & 0xff) != SQLITE_BUSY || std::chrono::steady_clock::now() >= deadline)
      throw RuntimeFailure("dictionary " + path_ + ": " + msg);
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::milliseconds(50));
  }
}

void Dictionary::add_context(const DictKey& key, const std::string& system_prompt) {
  Stmt s(db_, "INSERT OR IGNORE INTO contexts VALUES(?,?,?,?)", path_);
  s.text(1, key.scene), s.text(2, key.context), s.text(3, key.prompt_version);
  s.text(4, system_prompt);
  if (sqlite3_step(s.s) != SQLITE_DONE)
    throw RuntimeFailure("dictionary " + path_ + ": " + sqlite3_errmsg(db_));
}

bool Dictionary::find(const DictKey& key, const std::vector<std::string>& actions,
                      uint64_t state_key, std::vector<float>& ratings) const {
  Stmt s(db_,
         "SELECT action, rating FROM ratings WHERE scene=? AND context=? AND prompt_version=? "
         "AND state_key=?",
         path_);
  s.text(1, key.scene), s.text(2, key.context), s.text(3, key.prompt_version);
  sqlite3_bind_int64(s.s, 4, static_cast<sqlite3_int64>(state_key));
  ratings.assign(actions.size(), 0.0f);
  std::vector<uint8_t> have(actions.size(), 0);
  while (sqlite3_step(s.s) == SQLITE_ROW) {
    const std::string a = s.col(0);
    for (size_t i = 0; i < actions.size(); ++i)
      if (actions[i] == a) {
        ratings[i] = static_cast<float>(sqlite3_column_double(s.s, 1));
        have[i] = 1;
      }
  }
  return std::all_of(have.begin(), have.end(), [](uint8_t h) { return h != 0; });
}

void Dictionary::load(const DictKey& key, const std::vector<std::string>& actions,
                      const std::function<void(uint64_t, const std::vector<float>&)>& fn) const {
  Stmt s(db_,
         "SELECT state_key, action, rating FROM ratings WHERE scene=? AND context=? AND "
         "prompt_version=? ORDER BY state_key",
         path_);
  s.text(1, key.scene), s.text(2, key.context), s.text(3, key.prompt_version);
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < actions.size(); ++i) index[actions[i]] = i;
  bool have = false;
  uint64_t cur = 0;
  std::vector<float> r(actions.size());
  std::vector<uint8_t> seen(actions.size());
  auto flush = [&] {
    bool all = have;
    for (auto x : seen) all = all && x;
    if (all) fn(cur, r);
  };
  while (sqlite3_step(s.s) == SQLITE_ROW) {
    uint64_t k = static_cast<uint64_t>(sqlite3_column_int64(s.s, 0));
    if (!have || k != cur) {
      flush();
      have = true, cur = k;
      std::fill(seen.begin(), seen.end(), 0);
    }
    auto it = index.find(s.col(1));
    if (it == index.end()) continue;
    r[it->second] = static_cast<float>(sqlite3_column_double(s.s, 2));
    seen[it->second] = 1;
  }
  flush();
}

void Dictionary::insert(const DictKey& key, const std::vector<std::string>& actions,
                        const std::vector<DictEntry>& entries, const std::string& backend,
                        const std::string& model) {
  if (entries.empty()) return;
  const std::string now = utc_now();
  exec("BEGIN IMMEDIATE");
  try {
    Stmt s(db_, "INSERT OR REPLACE INTO ratings VALUES(?,?,?,?,?,?,?,?,?,?)", path_);
    for (const auto& e : entries)
      for (size_t a = 0; a < actions.size(); ++a) {
        sqlite3_reset(s.s);
        s.text(1, key.scene), s.text(2, key.context), s.text(3, key.prompt_version);
        sqlite3_bind_int64(s.s, 4, static_cast<sqlite3_int64>(e.state_key));
        s.text(5, e.state_text), s.text(6, actions[a]);
        sqlite3_bind_double(s.s, 7, e.ratings[a]);
        s.text(8, backend), s.text(9, model), s.text(10, now);
        if (sqlite3_step(s.s) != SQLITE_DONE)
          throw RuntimeFailure("dictionary " + path_ + ": " + sqlite3_errmsg(db_));
      }
    exec("COMMIT");
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<std::string> Dictionary::scenes() const {
  std::vector<std::string> out;
  Stmt s(db_, "SELECT DISTINCT scene FROM ratings ORDER BY scene", path_);
  while (sqlite3_step(s.s) == SQLITE_ROW) out.push_back(s.col(0));
  return out;
}

DictStats Dictionary::stats() const {
  DictStats st;
  {
    Stmt s(db_, "SELECT count(*) FROM ratings", path_);
    if (sqlite3_step(s.s) == SQLITE_ROW) st.entries = sqlite3_column_int64(s.s, 0);
  }
  {
    Stmt s(db_,
           "SELECT count(*) FROM (SELECT DISTINCT scene, context, prompt_version, state_key FROM "
           "ratings)",
           path_);
    if (sqlite3_step(s.s) == SQLITE_ROW) st.states = sqlite3_column_int64(s.s, 0);
  }
  {
    Stmt s(db_,
           "SELECT count(*) FROM (SELECT DISTINCT scene, context, prompt_version FROM ratings)",
           path_);
    if (sqlite3_step(s.s) == SQLITE_ROW) st.contexts = sqlite3_column_int64(s.s, 0);
  }
  {
    Stmt s(db_, "SELECT DISTINCT backend FROM ratings ORDER BY backend", path_);
    while (sqlite3_step(s.s) == SQLITE_ROW) st.backends.push_back(s.col(0));
  }
  return st;
}

void Dictionary::dump(const std::function<void(const DictRow&)>& fn) const {
  Stmt s(db_,
         "SELECT scene, context, prompt_version, state_key, state, action, rating, backend, "
         "model, created_at FROM ratings ORDER BY scene, context, prompt_version, state_key, "
         "action",
         path_);
  DictRow r;
  while (sqlite3_step(s.s) == SQLITE_ROW) {
    r.scene = s.col(0), r.context = s.col(1), r.prompt_version = s.col(2);
    r.state_key = static_cast<uint64_t>(sqlite3_column_int64(s.s, 3));
    r.state = s.col(4), r.action = s.col(5);
    r.rating = sqlite3_column_double(s.s, 6);
    r.backend = s.col(7), r.model = s.col(8), r.created_at = s.col(9);
    fn(r);
  }
}

}  // namespace ige::llm
