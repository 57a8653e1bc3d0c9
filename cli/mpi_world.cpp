#include "mpi_world.hpp"

#include <cstdlib>
#include <stdexcept>

#ifdef FLEXID_WITH_MPI
#include <mpi.h>
#endif

namespace flexid::cli {

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE", "PMI_RANK"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}

#ifdef FLEXID_WITH_MPI

bool built_with_mpi() { return true; }

namespace {
void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}
}  // namespace

MpiWorld::MpiWorld() {
  if (!launched_by_mpi()) return;
  int already = 0;
  check(MPI_Initialized(&already), "MPI_Initialized");
  if (!already) check(MPI_Init(nullptr, nullptr), "MPI_Init");
  initialized_ = !already;
  check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
  check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
}

MpiWorld::~MpiWorld() {
  if (initialized_) MPI_Finalize();
}

std::vector<std::string> MpiWorld::gather(const std::string& text) const {
  if (size_ == 1) return {text};
  const int n = static_cast<int>(text.size());
  std::vector<int> sizes(rank_ == 0 ? size_ : 0);
  check(MPI_Gather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, 0, MPI_COMM_WORLD), "MPI_Gather");
  std::vector<int> offsets(sizes.size());
  std::string all;
  if (rank_ == 0) {
    int total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[r] = total;
      total += sizes[r];
    }
    all.resize(static_cast<std::size_t>(total));
  }
  check(MPI_Gatherv(text.data(), n, MPI_CHAR, all.data(), sizes.data(), offsets.data(), MPI_CHAR, 0,
                    MPI_COMM_WORLD),
        "MPI_Gatherv");
  std::vector<std::string> out;
  if (rank_ != 0) return out;
  for (int r = 0; r < size_; ++r) {
    out.push_back(
        all.substr(static_cast<std::size_t>(offsets[r]), static_cast<std::size_t>(sizes[r])));
  }
  return out;
}

int MpiWorld::broadcast(int value) const {
  if (size_ > 1) check(MPI_Bcast(&value, 1, MPI_INT, 0, MPI_COMM_WORLD), "MPI_Bcast");
  return value;
}

bool MpiWorld::all(bool value) const {
  if (size_ == 1) return value;
  int mine = value ? 1 : 0, every = 0;
  check(MPI_Allreduce(&mine, &every, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD), "MPI_Allreduce");
  return every != 0;
}

#else

bool built_with_mpi() { return false; }
MpiWorld::MpiWorld() {}
MpiWorld::~MpiWorld() {}
std::vector<std::string> MpiWorld::gather(const std::string& text) const { return {text}; }
int MpiWorld::broadcast(int value) const { return value; }
bool MpiWorld::all(bool value) const { return value; }

#endif

}  // namespace flexid::cli
