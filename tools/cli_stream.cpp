// hgg stream: online recognition of an unsegmented recording, frame by frame (docs/STREAMING.md).
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/stream.h"

namespace hgg::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
std::istream* g_input = &std::cin;
}

void set_standard_input(std::istream* in) { g_input = in ? in : &std::cin; }

void add_stream(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    std::string model, input;
    std::string units = "m";
    bool segments_only = false;
    StreamParams stream;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "stream",
      "Recognise actions online in an unsegmented recording, one frame at a time: a "
      "generic-format sequence file (x y z of each joint of the model's topology per line), a "
      "native UTKinect joints file (a frame number first), or '-' for frames on standard input, "
      "decided as they arrive. Writes JSON lines: for every frame its current label (or none) "
      "and score, and for every action the recogniser closes its start, end, label and score "
      "(docs/STREAMING.md says how it decides). Needs a pyramid model (hgg train's default). "
      "Frames that are all zeros, hold NaN/Inf or a sentinel are dropped as loading drops them "
      "(their decision repeats the previous one, marked dropped) and the stream goes on; a line "
      "of the wrong size ends it with an error naming the line, once every frame before it has "
      "been decided and written.");
  sub->add_option("--model", o->model, "Model file from hgg train (pyramid)")->required();
  sub->add_option("input", o->input, "Recording file, or - for standard input")->required();
  sub->add_option("--units", o->units, "Units of the coordinates: m, cm or mm")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  sub->add_flag("--segments-only", o->segments_only,
                "Write the closed segments only, not a line per frame");
  sub->add_option("--windows", o->stream.windows,
                  "Window lengths in frames (default: the model's training sequences' 10th, "
                  "25th and 50th length percentiles)")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--stride", o->stream.stride, "Score the windows every N frames")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--min-frames", o->stream.min_frames,
                  "Frames a new label must lead before it becomes current")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--none-threshold", o->stream.none_threshold,
                  "Probability the leading label needs, else the frame is none")
      ->check(CLI::Range(0.0, 0.999999))
      ->capture_default_str();
  sub->add_option("--none-weight", o->stream.none_weight,
                  "The none class's probability is multiplied by this before the leading label "
                  "is found (below 1 favours the actions; only a model with a none class)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--confident", o->stream.confident,
                  "Probability at which a leading label becomes current at once, without "
                  "waiting --min-frames (0: off)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  sub->add_option("--none-class", o->stream.none_class,
                  "The model class that means no action, if it has one")
      ->capture_default_str();
  sub->add_option("--shift-fraction", o->stream.shift_fraction,
                  "With --segment-shift -1: the shift as this fraction of the median window")
      ->check(CLI::Range(0.0, 2.0))
      ->capture_default_str();
  sub->add_option("--segment-shift", o->stream.segment_shift,
                  "Move closed segments this many frames earlier (-1: half the median window)")
      ->check(CLI::Range(-1, 1000000))
      ->capture_default_str();
  sub->add_flag(
      "--relabel", o->stream.relabel,
      "Classify each closed segment again as a whole sequence, and label it so (a segment "
      "is then written once the next one closes)");
  sub->callback([o, &out, &err] {
    const Model model = load_model(o->model);
    StreamRecogniser recogniser(model, o->stream);  // refuses gg/som models, bad parameters
    const double factor = o->units == "m" ? 1.0 : o->units == "cm" ? 0.01 : 0.001;
    const bool from_stdin = o->input == "-";
    std::ifstream file;
    if (!from_stdin) {
      if (fs::is_directory(o->input))
        throw DataError(o->input, 0, "a directory: give one recording file (or - for stdin)");
      file.open(o->input, std::ios::binary);
      if (!file) throw DataError(o->input, 0, "cannot be opened");
    }
    std::istream& in = from_stdin ? *g_input : file;
    FrameLineReader reader(from_stdin ? "<stdin>" : o->input, model.topology.joint_count(), factor);
    std::vector<long> numbers;  // frame number of each frame (numbered input)
    std::size_t repeated = 0, dropped = 0;
    auto write = [&](const std::vector<StreamDecision>& decisions) {
      for (const StreamDecision& d : decisions) {
        dropped += d.dropped;
        if (o->segments_only) continue;
        json j{{"type", "frame"},
               {"frame", d.frame},
               {"label", d.name},
               {"action_id", d.label + 1},
               {"score", d.score}};
        if (reader.numbered()) j["source_frame"] = numbers[d.frame];
        if (d.dropped) j["dropped"] = true;
        out << j.dump() << "\n";
      }
      for (const StreamSegment& s : recogniser.take_segments()) {
        json j{{"type", "segment"}, {"start", s.start},         {"end", s.end},
               {"label", s.name},   {"action_id", s.label + 1}, {"score", s.score}};
        if (reader.numbered()) {
          j["start_source_frame"] = numbers[s.start];
          j["end_source_frame"] = numbers[s.end];
        }
        out << j.dump() << "\n";
      }
      if (from_stdin) out.flush();  // someone is waiting for each decision
    };
    std::string line;
    std::vector<double> frame;
    try {
      while (std::getline(in, line)) {
        const auto kind = reader.parse(line, frame);
        if (kind == FrameLineReader::Line::blank) continue;
        if (kind == FrameLineReader::Line::repeated) {
          ++repeated;
          continue;
        }
        numbers.push_back(reader.numbered() ? reader.frame_number()
                                            : static_cast<long>(numbers.size()));
        write(recogniser.push(frame));
      }
    } catch (...) {
      // Every frame before the bad line is decided and written, its open action closed.
      write(recogniser.finish());
      throw;
    }
    write(recogniser.finish());
    if (numbers.empty())
      fmt::print(err, "hgg stream: {} holds no frame: nothing decided\n", reader.source());
    if (repeated > 0 || dropped > 0)
      fmt::print(err,
                 "hgg stream: {} frames; {} dropped (no usable skeleton), {} repeated frame "
                 "numbers left out\n",
                 numbers.size(), dropped, repeated);
  });
}

}  // namespace hgg::cli
