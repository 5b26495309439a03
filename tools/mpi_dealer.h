// hgg experiment under an MPI launcher (mpirun, mpiexec, srun): the processes share the
// experiment's jobs through an MPI JobDealer (hgg/experiment.h). Built with HGG_MPI (Open MPI);
// without it, launched_by_mpi() still tells, so that the CLI can refuse to run one whole
// experiment per process into one directory.
#pragma once

#include <memory>

#include "hgg/experiment.h"

namespace hgg::cli {

// The number of processes an MPI launcher started this one among (1 when it was not started by
// one), from the environment the launchers set: Open MPI's OMPI_COMM_WORLD_SIZE, PMIx's
// PMIX_RANK with Slurm's SLURM_NTASKS (srun --mpi=pmix), MPICH's PMI_SIZE.
int launched_processes();

// True when this hgg can share jobs over MPI (built with HGG_MPI).
bool mpi_available();

// Requires: mpi_available() and launched_processes() > 1; at most one per process, for its
// lifetime (it initialises MPI, with MPI_THREAD_SERIALIZED, and finalises it).
// Ensures: a dealer over MPI_COMM_WORLD: rank 0 deals from a thread that answers the others'
// requests (polling, so that a waiting process uses no core), and hands its own threads jobs
// from memory; the others ask rank 0 for each job. Throws std::runtime_error if MPI cannot be
// initialised with the thread support it needs.
std::unique_ptr<JobDealer> make_mpi_dealer();

}  // namespace hgg::cli
