// The probe that set the stream recogniser's defaults (docs/STREAMING.md): UTKinect subjects 1-9,
// leave one out among them (subject 10 is never loaded into a model or scored), a pyramid model
// per fold trained as utkinect-stream trains (actions, and the gaps as "none"), the recogniser
// with the settings given, and the same model over fixed centred windows for comparison.
// Models are cached in --cache DIR (one file per fold), so that a sweep of the recogniser's
// settings fits each model once.
//
//   build/bench/stream_probe [--data DIR] [--cache DIR] [--windows 13,19,29] [--min-frames 4]
//                            [--none-threshold 0.4] [--shift -1] [--baseline yes]
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "hgg/config.h"
#include "hgg/eval.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/stream.h"

using namespace hgg;

int main(int argc, char** argv) {
  std::string data, cache = "stream-probe-models";
  StreamParams sp;
  bool baseline = false;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--data")
      data = v;
    else if (k == "--cache")
      cache = v;
    else if (k == "--min-frames")
      sp.min_frames = std::stoi(v);
    else if (k == "--none-threshold")
      sp.none_threshold = std::stod(v);
    else if (k == "--shift")
      sp.segment_shift = std::stoi(v);
    else if (k == "--baseline")
      baseline = v == "yes";
    else if (k == "--windows") {
      std::stringstream ss(v);
      std::string x;
      while (std::getline(ss, x, ',')) sp.windows.push_back(std::stoi(x));
    } else {
      fmt::print(stderr, "stream_probe: unknown option {}\n", k);
      return 2;
    }
  }
  try {
    const auto recordings = read_utkinect_recordings(find_data_root(data) / "utkinect");
    const std::vector<std::string> names{"walk",      "sitDown",   "standUp", "pickUp",
                                         "carry",     "throw",     "push",    "pull",
                                         "waveHands", "clapHands", "none"};
    const int none = 10;
    std::filesystem::create_directories(cache);
    F1Counts f50, bf50;
    double edit = 0, bedit = 0;
    long right = 0, segment_right = 0, base_right = 0, total = 0, missed = 0;
    int streams = 0;
    for (int subject = 1; subject <= 9; ++subject) {
      std::vector<const Recording*> train;
      for (const auto& r : recordings)
        if (r.subject != subject && r.subject != 10) train.push_back(&r);
      const auto file = std::filesystem::path(cache) / fmt::format("fold-{}.hgg", subject);
      Model m;
      if (std::filesystem::exists(file)) {
        m = load_model(file);
      } else {
        PipelineParams p = paper_params("utkinect", "all", Architecture::pyramid);
        p.seed = static_cast<std::uint64_t>(subject);
        m = fit_model(p, utkinect_topology(), stream_training_set(train, none), names);
        save_model(m, file);
      }
      StreamRecogniser rec(m, sp);
      for (const auto& r : recordings) {
        if (r.subject != subject) continue;
        const auto rows = static_cast<std::size_t>(r.frames.rows());
        const auto truth = frames_of(r.actions, rows);
        std::vector<int> online(rows, -1);
        auto take = [&](const std::vector<StreamDecision>& ds) {
          for (const auto& d : ds) online[d.frame] = d.label == none ? -1 : d.label;
        };
        for (Eigen::Index t = 0; t < r.frames.rows(); ++t)
          take(rec.push(r.frames.row(t).data(), static_cast<std::size_t>(r.frames.cols())));
        take(rec.finish());
        std::vector<LabelledSegment> pred;
        for (const auto& s : rec.take_segments())
          if (s.label != none) pred.push_back({s.start, s.end, s.label});
        const auto painted = frames_of(pred, rows);
        const auto true_segments = segments_of(truth);
        f50 += segmental_f1(true_segments, pred, 0.5);
        edit += edit_score(true_segments, pred);
        for (const long d : detection_delays(true_segments, online)) missed += d < 0;
        for (std::size_t t = 0; t < rows; ++t) {
          right += online[t] == truth[t];
          segment_right += painted[t] == truth[t];
        }
        total += static_cast<long>(rows);
        ++streams;
        if (!baseline) continue;
        const auto length = static_cast<std::size_t>(m.length_percentiles[2]);
        std::vector<int> base(rows, -1);
        for (std::size_t t = 0; t < rows; ++t) {
          const std::size_t len = std::min(length, rows);
          const std::size_t b = std::min(t >= len / 2 ? t - len / 2 : 0, rows - len);
          const auto p = m.predict(
              r.frames.middleRows(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(len)));
          const auto top = std::max_element(p.probabilities.begin(), p.probabilities.end());
          base[t] = (p.label == none || *top < StreamParams{}.none_threshold) ? -1 : p.label;
        }
        const auto bsegs = segments_of(base);
        bf50 += segmental_f1(true_segments, bsegs, 0.5);
        bedit += edit_score(true_segments, bsegs);
        for (std::size_t t = 0; t < rows; ++t) base_right += base[t] == truth[t];
      }
    }
    fmt::print("recogniser (windows {}, min_frames {}, none_threshold {}, shift {}):\n",
               sp.windows.empty() ? std::string("the model's")
                                  : fmt::format("{}", fmt::join(sp.windows, "/")),
               sp.min_frames, sp.none_threshold, sp.segment_shift);
    fmt::print(
        "  frames right {:.1f} % as decided, {:.1f} % by closed segments; F1@50 {:.1f}, "
        "edit {:.1f}, {} actions missed\n",
        100.0 * right / total, 100.0 * segment_right / total, f50.f1(), edit / streams, missed);
    if (baseline)
      fmt::print("fixed centred windows: frames right {:.1f} %, F1@50 {:.1f}, edit {:.1f}\n",
                 100.0 * base_right / total, bf50.f1(), bedit / streams);
  } catch (const std::exception& e) {
    fmt::print(stderr, "stream_probe: {}\n", e.what());
    return 1;
  }
}
