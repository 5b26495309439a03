// Trains one fixed-size SOM on frames from a .npy file and prints the wall time of the training
// alone; bench/compare-kohonen.sh runs it beside R kohonen on the same data and codebook.
//
//   som_bench FRAMES.npy ROWS COLS EPOCHS MODE THREADS R0 R1 SEED [CODEBOOK_OUT.csv]
// MODE is online or batch; schedules are linear, alpha 0.05 -> 0.01 as in kohonen's defaults.
#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include "hgg/io.h"
#include "hgg/random.h"
#include "hgg/som.h"

int main(int argc, char** argv) {
  if (argc < 10) {
    std::fprintf(stderr,
                 "usage: som_bench FRAMES.npy ROWS COLS EPOCHS online|batch THREADS R0 R1 SEED "
                 "[CODEBOOK_OUT.csv]\n");
    return 2;
  }
  const hgg::NpyArray a = hgg::read_npy(argv[1]);
  std::vector<float> x(a.data.begin(), a.data.end());
  const hgg::TrainingSet set = hgg::rows_as_blocks(x.data(), a.rows, static_cast<int>(a.cols));
  hgg::SomParams p;
  p.rows = std::stoi(argv[2]);
  p.cols = std::stoi(argv[3]);
  p.epochs = std::stoi(argv[4]);
  p.mode = hgg::parse_som_mode(argv[5]);
  p.threads = std::stoi(argv[6]);
  p.initial_radius = std::stod(argv[7]);
  p.final_radius = std::stod(argv[8]);
  p.seed = std::stoull(argv[9]);
  p.initial_learning_rate = 0.05;
  p.final_learning_rate = 0.01;
  p.schedule = hgg::SomSchedule::linear;
  // The initial codebook: distinct training frames drawn with the seed, as kohonen's default.
  hgg::NeuronGrid initial(p.rows, p.cols, set.dim);
  {
    hgg::Random rng(p.seed);
    std::vector<std::size_t> order(a.rows);
    for (std::size_t i = 0; i < a.rows; ++i) order[i] = i;
    rng.shuffle(order);
    std::vector<float> w;
    for (int i = 0; i < initial.size(); ++i)
      w.insert(w.end(), set.row(order[i]), set.row(order[i]) + set.dim);
    initial.set_weights(w);
  }
  if (argc > 10) {
    std::ofstream out(argv[10]);
    const auto w = initial.weights();
    for (int i = 0; i < initial.size(); ++i) {
      for (int k = 0; k < set.dim; ++k)
        out << (k ? "," : "") << fmt::format("{}", w[static_cast<std::size_t>(i) * set.dim + k]);
      out << "\n";
    }
  }
  hgg::Som som(p);
  const auto start = std::chrono::steady_clock::now();
  som.fit_from(set, initial);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("hgg %s som %dx%d, %zu x %d inputs, %d epochs, %d thread(s): %.3f s, final qe %.5f\n",
              argv[5], p.rows, p.cols, a.rows, set.dim, p.epochs, p.threads, seconds,
              som.stats().back().quantisation_error);
  std::printf("seconds=%.6f\n", seconds);
  return 0;
}
