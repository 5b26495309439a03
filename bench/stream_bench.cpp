// Online recognition's cost per frame, against issue 17's target (<= 1 ms a frame on one core):
// a pyramid model fitted on UTKinect subjects 1-9's recordings (actions and the stretches between
// them, as utkinect-stream trains), then subject 10's two recordings streamed frame by frame,
// repeatedly; prints the median time a frame over the repeats, the same with every tenth frame's
// windows scored (--stride), the same for a model trained with preprocess.canonical_side (each
// frame's activities computed for its mirror image too) and its ratio to the plain model's,
// and the process's peak resident memory.
//
//   stream_bench [--data DIR] [--repeats 5]
#include <fmt/format.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <string>
#include <vector>

#include "hgg/config.h"
#include "hgg/io.h"
#include "hgg/stream.h"

namespace {

double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string data;
  int repeats = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--data")
      data = argv[i + 1];
    else if (k == "--repeats")
      repeats = std::max(1, std::atoi(argv[i + 1]));
    else {
      fmt::print(stderr, "stream_bench: unknown option {}\n", k);
      return 2;
    }
  }
  try {
    const auto root = hgg::find_data_root(data);
    const auto recordings = hgg::read_utkinect_recordings(root / "utkinect");
    std::vector<const hgg::Recording*> train, test;
    for (const auto& r : recordings) (r.subject == 10 ? test : train).push_back(&r);
    std::vector<std::string> names{"walk", "sitDown", "standUp",   "pickUp",    "carry", "throw",
                                   "push", "pull",    "waveHands", "clapHands", "none"};
    hgg::PipelineParams p = hgg::paper_params("utkinect", "all", hgg::Architecture::pyramid);
    p.pyramid_map.threads = p.motion_map.threads = p.readout.threads = 1;
    const hgg::Model m =
        hgg::fit_model(p, hgg::utkinect_topology(), hgg::stream_training_set(train, 10), names);
    hgg::PipelineParams ps = p;
    ps.preprocess.canonical_side = true;
    const hgg::Model sided =
        hgg::fit_model(ps, hgg::utkinect_topology(), hgg::stream_training_set(train, 10), names);
    std::size_t frames = 0;
    for (const auto* r : test) frames += static_cast<std::size_t>(r->frames.rows());
    auto per_frame_ms = [&](const hgg::StreamParams& sp, const hgg::Model& model) {
      std::vector<double> ms;
      hgg::StreamRecogniser rec(model, sp);
      for (int k = 0; k < repeats; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        std::size_t decided = 0;
        for (const auto* r : test) {
          for (Eigen::Index t = 0; t < r->frames.rows(); ++t)
            decided += rec.push(r->frames.row(t).data(), 60).size();
          decided += rec.finish().size();
          rec.take_segments();
        }
        if (decided != frames) throw std::runtime_error("a frame was not decided");
        ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count() /
            static_cast<double>(frames));
      }
      return median(ms);
    };
    hgg::StreamParams every;
    hgg::StreamParams tenth;
    tenth.stride = 10;
    const hgg::StreamRecogniser probe(m, every);
    fmt::print(
        "model: posture map {} neurons, motion map {}, windows {}; {} frames streamed x {}\n",
        m.layer1.size(), m.motion_map.size(), fmt::join(probe.windows(), "/"), frames, repeats);
    const double a = per_frame_ms(every, m), b = per_frame_ms(tenth, m);
    const double c = per_frame_ms(every, sided);
    fmt::print("per frame, every frame's windows scored:   {:.3f} ms (target <= 1 ms)\n", a);
    fmt::print("per frame, every tenth frame's (stride 10): {:.3f} ms ({:.1f}x faster)\n", b,
               a / b);
    fmt::print("per frame, canonical_side, every frame's:  {:.3f} ms ({:.2f}x the plain model)\n",
               c, c / a);
    fmt::print("peak resident memory: {:.1f} MB\n", peak_mb());
  } catch (const std::exception& e) {
    fmt::print(stderr, "stream_bench: {}\n", e.what());
    return 1;
  }
}
