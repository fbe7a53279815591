#pragma once
/// The processes of one run (MPI ranks under `mpirun`, else one). Every collective here must be
/// called by every rank in the same order; with one process each is a copy or nothing. MPI is
/// optional at build time (IGE_HAVE_MPI, on when CMake finds it) and at run time: MPI starts only
/// when the process was launched by mpirun (its environment says so), so a plain `ige` never
/// needs an MPI daemon. The bytes and seconds of every collective are counted (stats()).
#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace ige {

struct CommStats {
  int64_t calls = 0;   ///< collectives and point-to-point sends made
  int64_t bytes = 0;   ///< bytes this rank sent
  double seconds = 0;  ///< wall time inside them
};

class Comm {
 public:
  /// Starts MPI when built with it and launched by mpirun (OMPI_COMM_WORLD_SIZE, PMI_SIZE or
  /// PMIX_RANK in the environment); otherwise the world is this process alone. Call once, first.
  static void init(int* argc, char*** argv);
  /// Ends MPI if init started it (atexit does it too).
  static void finalize();
  /// A fatal error on one rank of several: ends every rank with `code` (MPI_Abort), since the
  /// others would wait for it in their next collective. Returns when the world is one process.
  static void abort_all(int code);
  static Comm& world();
  /// A world of this process alone (for work each rank does on its own, e.g. one experiment run).
  static Comm& self();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }

  /// Rank r's contiguous share [first(r, n), first(r + 1, n)) of n items.
  int first(int r, int n) const { return static_cast<int>(static_cast<int64_t>(n) * r / size_); }

  /// Every rank's `mine` (counts[r] elements from rank r) into `all`, rank by rank.
  void allgather_bytes(const void* mine, size_t my_bytes, void* all,
                       std::span<const size_t> bytes_of_rank);
  template <class T>
  void allgather(std::span<const T> mine, std::span<T> all, std::span<const size_t> count_of_rank) {
    std::vector<size_t> b(count_of_rank.size());
    for (size_t r = 0; r < b.size(); ++r) b[r] = count_of_rank[r] * sizeof(T);
    allgather_bytes(mine.data(), mine.size() * sizeof(T), all.data(), b);
  }
  /// Root's bytes to every rank (resized there).
  void bcast(std::string& bytes, int root = 0);
  void bcast_bytes(void* data, size_t bytes, int root = 0);
  /// Every rank's strings, in rank order, on every rank.
  std::vector<std::string> allgather_strings(const std::vector<std::string>& mine);
  /// Sends to / receives from one rank (blocking), for ordered reductions.
  void send(const void* data, size_t bytes, int to);
  void recv(void* data, size_t bytes, int from);

  /// Sums, in rank order, each rank's ordered partial sums: rank r receives the running sum of
  /// ranks 0 .. r - 1 in `acc` (rank 0 starts from zeros), adds its own terms in order through
  /// add(acc), and passes it on; the last rank's total reaches every rank. So the float sum is
  /// the same sequence of additions one process makes.
  template <class AddFn>
  void ordered_sum(std::span<float> acc, AddFn add) {
    if (size_ == 1) {
      add(acc);
      return;
    }
    if (rank_ > 0) recv(acc.data(), acc.size_bytes(), rank_ - 1);
    add(acc);
    if (rank_ + 1 < size_) send(acc.data(), acc.size_bytes(), rank_ + 1);
    bcast_bytes(acc.data(), acc.size_bytes(), size_ - 1);
  }

  /// Totals over every collective, and by the kind the caller named (Kind below).
  const CommStats& stats() const { return stats_; }
  const std::map<std::string, CommStats>& stats_by_kind() const { return by_kind_; }
  /// Names what the collectives in its scope are for (e.g. "env", "grad"), for stats_by_kind.
  class Kind {
   public:
    Kind(Comm& c, const char* kind) : c_(c), prev_(c.kind_) { c.kind_ = kind; }
    ~Kind() { c_.kind_ = prev_; }
    Kind(const Kind&) = delete;
    Kind& operator=(const Kind&) = delete;

   private:
    Comm& c_;
    const char* prev_;
  };

 private:
  Comm(int rank, int size, bool mpi) : rank_(rank), size_(size), mpi_(mpi) {}
  int rank_, size_;
  bool mpi_;  // collectives go through MPI_COMM_WORLD
  CommStats stats_;
  std::map<std::string, CommStats> by_kind_;
  const char* kind_ = "other";
  friend struct CommTimer;
};

}  // namespace ige
