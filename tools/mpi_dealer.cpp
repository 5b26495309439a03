// The MPI job dealer (mpi_dealer.h). Rank 0 keeps the list of jobs; a thread of its answers
// every other rank's request for a job with the next one, or with "none" once all are dealt,
// and rank 0's own threads take theirs from the list directly. Every wait polls with a short
// sleep instead of blocking in MPI, which would spin a core that the jobs need (Open MPI's
// blocking calls busy-wait), most of all when ranks outnumber cores.
#include "mpi_dealer.h"

#include <fmt/format.h>

#include <cstdlib>
#include <string>

#ifdef HGG_WITH_MPI
#include <mpi.h>

#include <chrono>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>
#endif

namespace hgg::cli {

namespace {
int environment_count(const char* name) {
  const char* value = std::getenv(name);
  if (!value || !*value) return 0;
  char* end = nullptr;
  const long n = std::strtol(value, &end, 10);
  return (*end == '\0' && n > 0 && n < 1 << 24) ? static_cast<int>(n) : 0;
}
}  // namespace

int launched_processes() {
  if (const int n = environment_count("OMPI_COMM_WORLD_SIZE")) return n;
  if (const int n = environment_count("PMI_SIZE")) return n;
  if (std::getenv("PMIX_RANK")) {
    if (const int n = environment_count("SLURM_STEP_NUM_TASKS")) return n;
    if (const int n = environment_count("SLURM_NTASKS")) return n;
  }
  return 1;
}

#ifndef HGG_WITH_MPI

bool mpi_available() { return false; }

std::unique_ptr<JobDealer> make_mpi_dealer() {
  throw std::runtime_error("this hgg was built without MPI (configure with -DHGG_MPI=ON)");
}

#else

bool mpi_available() { return true; }

namespace {

constexpr int kRequestTag = 7101, kReplyTag = 7102;
constexpr long long kNone = -1;

// Waits for a non-blocking MPI operation, sleeping between tests. (clang-tidy's MPI checker
// reports every request waited for here as never waited for: it does not follow the call.)
void wait_for(MPI_Request& request, std::chrono::milliseconds pause) {
  for (int done = 0;;) {
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (done) return;
    std::this_thread::sleep_for(pause);
  }
}

class MpiJobDealer final : public JobDealer {
 public:
  MpiJobDealer() {
    int provided = 0;
    if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided) != MPI_SUCCESS)
      throw std::runtime_error("MPI_Init_thread failed");
    if (provided < MPI_THREAD_SERIALIZED) {
      MPI_Finalize();
      throw std::runtime_error(fmt::format(
          "this MPI library gives thread support level {} only; hgg needs "
          "MPI_THREAD_SERIALIZED ({}): one thread of a process talks to the others while the "
          "rest train",
          provided, MPI_THREAD_SERIALIZED));
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks_);
  }

  ~MpiJobDealer() override {
    // A leader that stopped between dealing and finishing (it threw) cannot join the dealing
    // thread, which waits for every other rank: end them all, leaving the unfinished jobs to
    // --resume. Otherwise every rank finalises, as MPI requires.
    if (dispatcher_.joinable()) MPI_Abort(MPI_COMM_WORLD, 1);
    MPI_Finalize();
  }

  int rank() const override { return rank_; }
  int ranks() const override { return ranks_; }

  std::string share_setup(const std::string& leader_error) override {
    long long size = rank_ == 0 ? static_cast<long long>(leader_error.size()) : 0;
    MPI_Request request;
    MPI_Ibcast(&size, 1, MPI_LONG_LONG, 0, MPI_COMM_WORLD, &request);
    wait_for(request, std::chrono::milliseconds(20));
    std::string text = rank_ == 0 ? leader_error : std::string(static_cast<std::size_t>(size), ' ');
    if (size > 0) {
      MPI_Request text_request;
      MPI_Ibcast(text.data(), static_cast<int>(size), MPI_CHAR, 0, MPI_COMM_WORLD, &text_request);
      wait_for(text_request, std::chrono::milliseconds(20));
    }
    return text;
  }

  void deal(std::vector<std::size_t> jobs) override {
    jobs_ = std::move(jobs);
    if (ranks_ > 1) dispatcher_ = std::thread([this] { answer_requests(); });
  }

  std::optional<std::size_t> next() override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (rank_ == 0) return take();
    if (exhausted_) return std::nullopt;
    int ask = 0;
    MPI_Send(&ask, 1, MPI_INT, 0, kRequestTag, MPI_COMM_WORLD);
    long long job = kNone;
    MPI_Request request;
    MPI_Irecv(&job, 1, MPI_LONG_LONG, 0, kReplyTag, MPI_COMM_WORLD, &request);
    wait_for(request, std::chrono::milliseconds(1));
    if (job == kNone) {
      exhausted_ = true;
      return std::nullopt;
    }
    return static_cast<std::size_t>(job);
  }

  long finish(long failures) override {
    if (dispatcher_.joinable()) dispatcher_.join();  // every other rank has been told "none"
    long total = 0;
    MPI_Request request;
    MPI_Iallreduce(&failures, &total, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD, &request);
    wait_for(request, std::chrono::milliseconds(20));
    return total;
  }

 private:
  // With mutex_ held.
  std::optional<std::size_t> take() {
    if (next_ == jobs_.size()) return std::nullopt;
    return jobs_[next_++];
  }

  // Rank 0's thread: the only one of rank 0 calling MPI between deal() and finish().
  void answer_requests() {
    for (int told_none = 0; told_none < ranks_ - 1;) {
      int pending = 0;
      MPI_Status status;
      MPI_Iprobe(MPI_ANY_SOURCE, kRequestTag, MPI_COMM_WORLD, &pending, &status);
      if (!pending) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      int ask = 0;
      MPI_Recv(&ask, 1, MPI_INT, status.MPI_SOURCE, kRequestTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      long long job = kNone;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (const auto k = take()) job = static_cast<long long>(*k);
      }
      if (job == kNone) ++told_none;
      MPI_Send(&job, 1, MPI_LONG_LONG, status.MPI_SOURCE, kReplyTag, MPI_COMM_WORLD);
    }
  }

  int rank_ = 0, ranks_ = 1;
  std::mutex mutex_;
  std::vector<std::size_t> jobs_;
  std::size_t next_ = 0;
  bool exhausted_ = false;
  std::thread dispatcher_;
};

}  // namespace

std::unique_ptr<JobDealer> make_mpi_dealer() { return std::make_unique<MpiJobDealer>(); }

#endif

}  // namespace hgg::cli
