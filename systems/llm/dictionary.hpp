#pragma once
/// The dictionary D in SQLite: (scene, context, prompt version, state key, action) -> rating, with
/// provenance (backend, model, time) and the state's text. WAL journal; every batch of new
/// ratings goes in one transaction, so a killed process loses nothing that was committed.
/// `context` is a hash of the system prompt (task and goal text), so e.g. two DeepSea sizes
/// never share ratings.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

struct sqlite3;

namespace ige::llm {

struct DictKey {
  std::string scene;           ///< e.g. "deepsea/paper"
  std::string context;         ///< hex hash of the system prompt
  std::string prompt_version;  ///< e.g. "v1" or "v1-cot"
};

struct DictEntry {
  uint64_t state_key = 0;
  std::string state_text;      ///< phi(s)
  std::vector<float> ratings;  ///< one per action
};

struct DictStats {
  int64_t states = 0;    ///< distinct (scene, context, version, state)
  int64_t entries = 0;   ///< (state, action) rows
  int64_t contexts = 0;  ///< distinct (scene, context, version)
  std::vector<std::string> backends;
};

struct DictRow {
  std::string scene, context, prompt_version, state, action, backend, model, created_at;
  uint64_t state_key = 0;
  double rating = 0;
};

class Dictionary {
 public:
  /// The schema this build writes (SQLite's user_version; 0 in files from before the mark).
  static constexpr int kSchemaVersion = 1;
  /// Opens or creates the file; `read_only` opens an existing file without creating it.
  /// Throws RuntimeFailure naming the file on failure, and without writing to it when the file
  /// is not a dictionary (not SQLite, or SQLite without a ratings table) or of a newer schema.
  explicit Dictionary(const std::string& path, bool read_only = false);
  ~Dictionary();
  Dictionary(const Dictionary&) = delete;
  Dictionary& operator=(const Dictionary&) = delete;

  const std::string& path() const { return path_; }

  /// Records the system prompt behind a context (once).
  void add_context(const DictKey& key, const std::string& system_prompt);
  /// Calls fn for every state under `key` that has a rating for each of `actions`.
  void load(const DictKey& key, const std::vector<std::string>& actions,
            const std::function<void(uint64_t state_key, const std::vector<float>&)>& fn) const;
  /// The ratings of one state under `key`, in the order of `actions`; false when the file has
  /// no rating of it for every action (another process sharing the file may have added it).
  bool find(const DictKey& key, const std::vector<std::string>& actions, uint64_t state_key,
            std::vector<float>& ratings) const;
  /// Stores validated ratings in one transaction.
  void insert(const DictKey& key, const std::vector<std::string>& actions,
              const std::vector<DictEntry>& entries, const std::string& backend,
              const std::string& model);
  DictStats stats() const;
  /// The scenes whose ratings the file holds ("deepsea/paper", "roman/case7", ...), sorted.
  std::vector<std::string> scenes() const;
  void dump(const std::function<void(const DictRow&)>& fn) const;

 private:
  void exec(const char* sql) const;
  std::string path_;
  sqlite3* db_ = nullptr;
};

}  // namespace ige::llm
