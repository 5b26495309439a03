// Winner-search kernel: GFLOP/s and fraction of this machine's FP32 peak, the peak measured by a
// register-resident FMA loop in the same run, just before and after each benchmark. Counts 3
// flops per weight (subtract, multiply, add) for the direct ||x - w||^2 search.
//
//   build/bench/bench_winner --benchmark_min_time=0.2
#include <benchmark/benchmark.h>
#include <immintrin.h>

#include <chrono>
#include <cstdio>
#include <vector>

#include "hgg/map.h"
#include "hgg/random.h"

namespace {

double g_peak_flops = 0;  // FP32 flop/s of one core, measured at start-up

// Independent FMA chains in registers: the machine's FP32 peak for one thread, the best of five
// runs of kIterations x 12 FMAs.
double measure_peak(long kIterations = 20'000'000) {
#if defined(__AVX512F__)
  __m512 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm512_set1_ps(1.0f + i * 1e-3f);
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  constexpr int kWidth = 16;
#else
  __m256 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm256_set1_ps(1.0f + i * 1e-3f);
  const __m256 a = _mm256_set1_ps(0.999999f), b = _mm256_set1_ps(1e-7f);
  constexpr int kWidth = 8;
#endif
  double best = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto start = std::chrono::steady_clock::now();
    for (long i = 0; i < kIterations; ++i)
      for (int k = 0; k < 12; ++k)
#if defined(__AVX512F__)
        acc[k] = _mm512_fmadd_ps(acc[k], a, b);
#else
        acc[k] = _mm256_fmadd_ps(acc[k], a, b);
#endif
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    float sink = 0;
    for (int k = 0; k < 12; ++k) {
      float tmp[16];
#if defined(__AVX512F__)
      _mm512_storeu_ps(tmp, acc[k]);
#else
      _mm256_storeu_ps(tmp, acc[k]);
#endif
      sink += tmp[0];
    }
    benchmark::DoNotOptimize(sink);
    best = std::max(best, 2.0 * kWidth * 12 * static_cast<double>(kIterations) / s);
  }
  return best;
}

void BM_Peak(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(g_peak_flops);
  state.counters["GFLOPs"] = g_peak_flops / 1e9;
}
BENCHMARK(BM_Peak)->Iterations(1);

// The shared machine's speed drifts, by a quarter at times, from one minute to the next (the
// FMA loop drifts with it), so each benchmark's fraction of peak is taken against the peak
// measured just before and just after it: the mean of the two, each the best of five 10 ms runs.
class AdjacentPeak {
 public:
  AdjacentPeak() : before_(measure_peak(1'000'000)) {}
  void report(benchmark::State& state, double flops) const {
    const double peak = 0.5 * (before_ + measure_peak(1'000'000));
    state.counters["GFLOPs"] = benchmark::Counter(flops / 1e9, benchmark::Counter::kIsRate);
    state.counters["peak_fraction"] = benchmark::Counter(flops / peak, benchmark::Counter::kIsRate);
    state.counters["peak_GFLOPs"] = peak / 1e9;
  }

 private:
  double before_;
};

// A near-square grid of about `neurons` neurons with U[0,1] weights.
hgg::NeuronGrid random_grid(int neurons, int dim, hgg::Random& rng) {
  int rows = 1;
  while ((rows + 1) * (rows + 1) <= neurons) ++rows;
  hgg::NeuronGrid grid(rows, neurons / rows, dim);
  std::vector<float> w(static_cast<std::size_t>(grid.size()) * dim);
  for (auto& v : w) v = static_cast<float>(rng.uniform());
  grid.set_weights(w);
  return grid;
}

void BM_WinnerSearch(benchmark::State& state) {
  const int neurons = static_cast<int>(state.range(0)), dim = static_cast<int>(state.range(1));
  hgg::Random rng(1);
  const hgg::NeuronGrid grid = random_grid(neurons, dim, rng);
  constexpr int kInputs = 64;
  std::vector<float> x(static_cast<std::size_t>(kInputs) * dim);
  for (auto& v : x) v = static_cast<float>(rng.uniform());
  long n = 0;
  const AdjacentPeak peak;
  for (auto _ : state) {
    benchmark::DoNotOptimize(grid.winner(&x[static_cast<std::size_t>(n % kInputs) * dim]));
    ++n;
  }
  const double flops = 3.0 * grid.size() * dim * static_cast<double>(n);
  peak.report(state, flops);
  state.counters["neurons"] = grid.size();
}
BENCHMARK(BM_WinnerSearch)
    ->ArgsProduct({{4, 36, 100, 400, 900, 1600, 2500}, {12, 60, 180}})
    ->ArgNames({"neurons", "dim"});

// The ceiling of the one-input search for maps beyond L1: the weights read in its order (four
// blocks side by side, one 64-byte vector of each per dimension) with one add per vector and no
// other work (dimensions taken in pairs: an even dimension is assumed). Reports the bandwidth, and
// the fraction of peak a kernel doing 3 flops per 4-byte weight would reach at that bandwidth.
void BM_WeightStream(benchmark::State& state) {
  const int neurons = static_cast<int>(state.range(0)), dim = static_cast<int>(state.range(1));
  constexpr int kBlock = hgg::NeuronGrid::kBlock, G = 4;
  const int blocks = (neurons + kBlock - 1) / kBlock / G * G;  // whole groups only
  const std::size_t stride = static_cast<std::size_t>(dim) * kBlock;
  hgg::AlignedFloats w(blocks * stride);
  hgg::Random rng(1);
  for (auto& v : w) v = static_cast<float>(rng.uniform());
  long passes = 0;
  const AdjacentPeak peak;
  for (auto _ : state) {
#if defined(__AVX512F__)
    __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0;
    for (int b = 0; b < blocks; b += G) {
      const float* p = w.data() + b * stride;
      for (int k = 0; k + 1 < dim; k += 2, p += 2 * kBlock) {  // two sums per block: no latency
        a0 = _mm512_add_ps(a0, _mm512_load_ps(p));
        a1 = _mm512_add_ps(a1, _mm512_load_ps(p + stride));
        a2 = _mm512_add_ps(a2, _mm512_load_ps(p + 2 * stride));
        a3 = _mm512_add_ps(a3, _mm512_load_ps(p + 3 * stride));
        a4 = _mm512_add_ps(a4, _mm512_load_ps(p + kBlock));
        a5 = _mm512_add_ps(a5, _mm512_load_ps(p + stride + kBlock));
        a6 = _mm512_add_ps(a6, _mm512_load_ps(p + 2 * stride + kBlock));
        a7 = _mm512_add_ps(a7, _mm512_load_ps(p + 3 * stride + kBlock));
      }
    }
    const __m512 sum = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3)),
                                     _mm512_add_ps(_mm512_add_ps(a4, a5), _mm512_add_ps(a6, a7)));
    benchmark::DoNotOptimize(sum);
#else
    float sum = 0;
    for (float v : w) sum += v;
    benchmark::DoNotOptimize(sum);
#endif
    ++passes;
  }
  const double bytes = 4.0 * static_cast<double>(w.size()) * static_cast<double>(passes);
  state.counters["GBps"] = benchmark::Counter(bytes / 1e9, benchmark::Counter::kIsRate);
  peak.report(state, 3.0 * bytes / 4.0);  // as if each weight carried the search's 3 flops
  state.counters["neurons"] = blocks * kBlock;
}
BENCHMARK(BM_WeightStream)
    ->ArgsProduct({{900, 1600, 2500}, {12, 60, 180}})
    ->ArgNames({"neurons", "dim"});

// What growing-grid training runs: the winners of 16 inputs from one pass over the weights
// (distances_sq_many, one thread) and a scan of each input's distances (winner_of).
void BM_WinnerSearchLookahead(benchmark::State& state) {
  const int neurons = static_cast<int>(state.range(0)), dim = static_cast<int>(state.range(1));
  hgg::Random rng(1);
  const hgg::NeuronGrid grid = random_grid(neurons, dim, rng);
  constexpr int kInputs = 16;
  std::vector<float> x(static_cast<std::size_t>(kInputs) * dim);
  for (auto& v : x) v = static_cast<float>(rng.uniform());
  const float* xs[kInputs];
  for (int j = 0; j < kInputs; ++j) xs[j] = &x[static_cast<std::size_t>(j) * dim];
  hgg::AlignedFloats d(static_cast<std::size_t>(kInputs) * grid.padded_size());
  long n = 0;
  const AdjacentPeak peak;
  for (auto _ : state) {
    grid.distances_sq_many(xs, kInputs, d.data(), 1);
    for (int j = 0; j < kInputs; ++j)
      benchmark::DoNotOptimize(hgg::NeuronGrid::winner_of(
          d.data() + static_cast<std::size_t>(j) * grid.padded_size(), grid.size()));
    n += kInputs;
  }
  const double flops = 3.0 * grid.size() * dim * static_cast<double>(n);
  peak.report(state, flops);
  state.counters["neurons"] = grid.size();
}
BENCHMARK(BM_WinnerSearchLookahead)
    ->ArgsProduct({{4, 36, 100, 400, 900, 1600, 2500}, {12, 60, 180}})
    ->ArgNames({"neurons", "dim"});

// The scan alone: winner and runner-up of one row of distances (what the look-ahead kernel's
// time includes after its pass over the weights), in nanoseconds per row.
void BM_WinnerOf(benchmark::State& state) {
  const int neurons = static_cast<int>(state.range(0));
  hgg::Random rng(1);
  constexpr int kRows = 16;
  hgg::AlignedFloats d(static_cast<std::size_t>(kRows) * neurons);
  for (auto& v : d) v = static_cast<float>(rng.uniform());
  long n = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(hgg::NeuronGrid::winner_of(
        d.data() + static_cast<std::size_t>(n % kRows) * neurons, neurons));
    ++n;
  }
  state.counters["neurons"] = neurons;
}
BENCHMARK(BM_WinnerOf)->Arg(100)->Arg(900)->Arg(1600)->Arg(2500)->ArgName("neurons");

}  // namespace

int main(int argc, char** argv) {
  g_peak_flops = measure_peak();
  std::fprintf(stderr, "measured FP32 peak of one core: %.1f GFLOP/s\n", g_peak_flops / 1e9);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
