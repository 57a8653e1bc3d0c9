#pragma once
// The MPI world of `mpirun -n N flexid scenarios run ...` (docs/scenarios.md), wrapped once.
// MPI is initialized only when the process was started by an MPI launcher (its environment
// says so), so every other command and every plain `flexid scenarios run` starts as before.
// Built without MPI (-DFLEXID_WITH_MPI=OFF), a launch under mpirun is detected and refused
// with how to enable it.
#include <string>
#include <vector>

namespace flexid::cli {

/// True when an MPI launcher (mpirun/mpiexec of OpenMPI, MPICH's PMI, Slurm's srun --mpi)
/// started this process.
bool launched_by_mpi();
/// Whether this binary has MPI (FLEXID_WITH_MPI).
bool built_with_mpi();

class MpiWorld {
 public:
  /// Initializes MPI when launched_by_mpi() and built_with_mpi(); else a world of one.
  MpiWorld();
  ~MpiWorld();
  MpiWorld(const MpiWorld&) = delete;
  MpiWorld& operator=(const MpiWorld&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  /// Every rank's text on rank 0 (in rank order); other ranks get an empty vector.
  std::vector<std::string> gather(const std::string& text) const;
  /// Rank 0's value on every rank.
  int broadcast(int value) const;
  /// Whether value is true on every rank (on every rank; a barrier too).
  bool all(bool value) const;

 private:
  bool initialized_ = false;
  int rank_ = 0, size_ = 1;
};

}  // namespace flexid::cli
