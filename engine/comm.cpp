#include "engine/comm.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>

#include "engine/error.hpp"

#ifdef IGE_HAVE_MPI
#define OMPI_SKIP_MPICXX 1  // the C API only: the C++ bindings would need libmpi_cxx
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace ige {
namespace {

Comm* g_world = nullptr;
#ifdef IGE_HAVE_MPI
bool g_started_mpi = false;
#endif

#ifdef IGE_HAVE_MPI
void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw RuntimeFailure(std::string("MPI: ") + what + " failed");
}
// MPI counts are ints: larger messages go in pieces.
constexpr size_t kPiece = size_t{1} << 30;
#endif

bool launched_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

}  // namespace

// Counts one collective's bytes and time into the totals and its kind's.
struct CommTimer {
  Comm& c;
  size_t bytes;
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  CommTimer(Comm& comm, size_t b) : c(comm), bytes(b) {}
  ~CommTimer() {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (CommStats* st : {&c.stats_, &c.by_kind_[c.kind_]}) {
      ++st->calls;
      st->bytes += static_cast<int64_t>(bytes);
      st->seconds += s;
    }
  }
};

void Comm::init(int* argc, char*** argv) {
  if (g_world) return;
  int rank = 0, size = 1;
  bool mpi = false;
#ifdef IGE_HAVE_MPI
  if (launched_by_mpirun()) {
    int provided = 0;
    check(MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
    g_started_mpi = true;
    std::atexit(&Comm::finalize);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    mpi = size > 1;
  }
#else
  (void)argc;
  (void)argv;
  if (launched_by_mpirun() && std::getenv("OMPI_COMM_WORLD_SIZE") &&
      std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) > 1)
    throw UsageError(
        "this ige was built without MPI, but mpirun started it with several ranks: install "
        "libopenmpi-dev and rebuild (scripts/build.sh), or run it without mpirun");
#endif
  g_world = new Comm(rank, size, mpi);
}

void Comm::finalize() {
#ifdef IGE_HAVE_MPI
  if (g_started_mpi) {
    int done = 0;
    MPI_Finalized(&done);
    if (!done) MPI_Finalize();
    g_started_mpi = false;
  }
#endif
}

void Comm::abort_all(int code) {
#ifdef IGE_HAVE_MPI
  if (g_world && g_world->mpi_) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  (void)code;
}

Comm& Comm::world() {
  if (!g_world) g_world = new Comm(0, 1, false);  // a library user that never called init
  return *g_world;
}

Comm& Comm::self() {
  static Comm c(0, 1, false);
  return c;
}

void Comm::allgather_bytes(const void* mine, size_t my_bytes, void* all,
                           std::span<const size_t> bytes_of_rank) {
  IGE_ASSERT(bytes_of_rank.size() == static_cast<size_t>(size_), "one count per rank");
  IGE_ASSERT(bytes_of_rank[static_cast<size_t>(rank_)] == my_bytes, "this rank's count");
  if (!mpi_) {
    if (my_bytes) std::memmove(all, mine, my_bytes);
    return;
  }
#ifdef IGE_HAVE_MPI
  CommTimer t(*this, my_bytes);
  size_t total = 0;
  std::vector<int> counts(static_cast<size_t>(size_)), displs(static_cast<size_t>(size_));
  bool small = true;
  for (int r = 0; r < size_; ++r) {
    small = small && bytes_of_rank[static_cast<size_t>(r)] < kPiece && total < kPiece;
    counts[static_cast<size_t>(r)] = static_cast<int>(bytes_of_rank[static_cast<size_t>(r)]);
    displs[static_cast<size_t>(r)] = static_cast<int>(total);
    total += bytes_of_rank[static_cast<size_t>(r)];
  }
  if (small) {
    check(MPI_Allgatherv(mine, static_cast<int>(my_bytes), MPI_BYTE, all, counts.data(),
                         displs.data(), MPI_BYTE, MPI_COMM_WORLD),
          "MPI_Allgatherv");
    return;
  }
  // Large: each rank's block from its owner by broadcast, in pieces.
  size_t off = 0;
  for (int r = 0; r < size_; ++r) {
    char* dst = static_cast<char*>(all) + off;
    if (r == rank_ && my_bytes) std::memmove(dst, mine, my_bytes);
    for (size_t p = 0; p < bytes_of_rank[static_cast<size_t>(r)]; p += kPiece) {
      size_t n = std::min(kPiece, bytes_of_rank[static_cast<size_t>(r)] - p);
      check(MPI_Bcast(dst + p, static_cast<int>(n), MPI_BYTE, r, MPI_COMM_WORLD), "MPI_Bcast");
    }
    off += bytes_of_rank[static_cast<size_t>(r)];
  }
#endif
}

void Comm::bcast_bytes(void* data, size_t bytes, int root) {
  if (!mpi_) return;
#ifdef IGE_HAVE_MPI
  CommTimer t(*this, rank_ == root ? bytes * static_cast<size_t>(size_ - 1) : 0);
  for (size_t p = 0; p < bytes; p += kPiece)
    check(MPI_Bcast(static_cast<char*>(data) + p, static_cast<int>(std::min(kPiece, bytes - p)),
                    MPI_BYTE, root, MPI_COMM_WORLD),
          "MPI_Bcast");
#else
  (void)data;
  (void)bytes;
  (void)root;
#endif
}

void Comm::bcast(std::string& bytes, int root) {
  if (!mpi_) return;
  uint64_t n = bytes.size();
  bcast_bytes(&n, sizeof n, root);
  bytes.resize(n);
  bcast_bytes(bytes.data(), n, root);
}

std::vector<std::string> Comm::allgather_strings(const std::vector<std::string>& mine) {
  if (!mpi_) return mine;
  std::string packed;
  for (const auto& s : mine) {
    uint64_t n = s.size();
    packed.append(reinterpret_cast<const char*>(&n), sizeof n);
    packed += s;
  }
  std::vector<uint64_t> sizes(static_cast<size_t>(size_));
  uint64_t my = packed.size();
  std::vector<size_t> eight(static_cast<size_t>(size_), sizeof(uint64_t));
  allgather_bytes(&my, sizeof my, sizes.data(), eight);
  std::vector<size_t> b(sizes.begin(), sizes.end());
  size_t total = 0;
  for (size_t x : b) total += x;
  std::string all(total, '\0');
  allgather_bytes(packed.data(), packed.size(), all.data(), b);
  std::vector<std::string> out;
  for (size_t p = 0; p < all.size();) {
    uint64_t n = 0;
    std::memcpy(&n, all.data() + p, sizeof n);
    p += sizeof n;
    out.emplace_back(all, p, n);
    p += n;
  }
  return out;
}

void Comm::send(const void* data, size_t bytes, int to) {
#ifdef IGE_HAVE_MPI
  IGE_ASSERT(mpi_, "send needs MPI");
  CommTimer t(*this, bytes);
  for (size_t p = 0; p < bytes; p += kPiece)
    check(MPI_Send(static_cast<const char*>(data) + p,
                   static_cast<int>(std::min(kPiece, bytes - p)), MPI_BYTE, to, 7, MPI_COMM_WORLD),
          "MPI_Send");
#else
  (void)data;
  (void)bytes;
  (void)to;
  IGE_ASSERT(false, "send needs MPI");
#endif
}

void Comm::recv(void* data, size_t bytes, int from) {
#ifdef IGE_HAVE_MPI
  IGE_ASSERT(mpi_, "recv needs MPI");
  CommTimer t(*this, 0);
  for (size_t p = 0; p < bytes; p += kPiece)
    check(MPI_Recv(static_cast<char*>(data) + p, static_cast<int>(std::min(kPiece, bytes - p)),
                   MPI_BYTE, from, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
          "MPI_Recv");
#else
  (void)data;
  (void)bytes;
  (void)from;
  IGE_ASSERT(false, "recv needs MPI");
#endif
}

}  // namespace ige
