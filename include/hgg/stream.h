// Online recognition (docs/STREAMING.md): a trained pyramid model applied to an unsegmented
// stream of skeleton frames, one frame at a time. Each frame is preprocessed and its activities
// over the model's maps are computed once, on arrival; every decision pools those activities
// over windows that end at the frame (the model's own pyramid pattern and read-out), and a
// hysteresis turns the windows' evidence into a label per frame and into closed segments.
// Memory is bounded by the longest window, whatever the stream's length.
#pragma once

#include <cstddef>
#include <deque>
#include <string>
#include <vector>

#include "hgg/activity_pyramid.h"
#include "hgg/dataset.h"
#include "hgg/pipeline.h"
#include "hgg/preprocess.h"

namespace hgg {

struct StreamParams {
  // Window lengths in (kept) frames, each ending at the frame decided. Empty: the model's
  // training sequences' 10th, 25th and 50th length percentiles (Model::length_percentiles):
  // short windows, because a window ending at the frame decided sees an action only once much
  // of it has passed (docs/STREAMING.md: longer ones were later and no more accurate).
  std::vector<int> windows;
  // Windows are scored every `stride` kept frames; the frames between reuse the last evidence.
  int stride = 1;
  // A label other than the current one becomes current once it has led the evidence for this
  // many consecutive frames (the hysteresis that keeps one action from breaking into pieces).
  // 8 and the threshold below: chosen by nested selection on the training subjects of
  // utkinect-stream's folds (experiments/utkinect-stream-select.json: 6 and 0.3, where 4 and
  // 0.4 had been; experiments/utkinect-stream-select-threshold.json, with none_weight 0.25: 8).
  int min_frames = 8;
  // The evidence's leading class must reach this probability (calibrated, Model::calibration),
  // or the frame is "none". 0: never none by this rule (a model with a none class still says
  // so).
  double none_threshold = 0.3;
  // The none class's probability is multiplied by this before the evidence's leader is found
  // (1: as calibrated). Below 1 favours the actions: UTKinect's stretches between actions hold
  // walking, so that with them as a class (the way utkinect-stream trains) walk and carry
  // windows are mostly decided none. Only a model with a none class is affected. 0.25: chosen
  // by nested selection on the training subjects of utkinect-stream's folds
  // (experiments/utkinect-stream-none.json; 1 before).
  double none_weight = 0.25;
  // A leading label whose probability reaches this becomes current at once, without waiting
  // min_frames: the hysteresis is for uncertain evidence, and an action shorter than
  // min_frames frames of clear evidence would otherwise be missed. 0: never (off).
  double confident = 0;
  // The model class meaning "no action" (its frames are decided "none"; its segments are not
  // reported), when the model has a class of that name.
  std::string none_class = "none";
  // Frames over which the body's size is averaged (an exponential moving mean with this horizon,
  // for scale = body): long enough to hold a person's size steady through an action, short
  // enough to follow a new person.
  int size_horizon = 300;
  // Closed segments are moved earlier by this many frames: the windows end at the frame
  // decided, so evidence for an action rises and falls about half a window after the action
  // does. -1: shift_fraction of the median window.
  int segment_shift = -1;
  // With segment_shift -1: the shift as this fraction of the median window (truncated to whole
  // frames). 0.5: the window's middle, where the evidence turns.
  double shift_fraction = 0.5;
  // Each closed segment classified again as the whole sequence it is (Model::predict over its
  // own frames: what the model was trained on, a segmented action), and labelled so; a segment
  // the model calls none_class is not reported, and one that continues the segment before it
  // with the same label joins it (a segment is then reported once the next one closes). The
  // per-frame decisions are not changed: they are what was known at the frame. The frames of
  // at most the last 8 longest windows are kept for it (a longer segment is classified by its
  // last ones).
  bool relabel = false;
};
// Throws std::invalid_argument naming the field: windows each >= 1 (at most 100000), stride >= 1,
// min_frames >= 1, none_threshold in [0, 1), none_weight finite and >= 0,
// confident 0 or in (none_threshold, 1],
// size_horizon >= 1, segment_shift >= -1, shift_fraction in [0, 2].
void validate(const StreamParams& params);

// The leading class of `probabilities` with the none class's weighted by `none_weight`
// (StreamParams::none_weight): the first index of the largest weighted value. `none_index` < 0:
// no none class, the plain first maximum. Requires: probabilities not empty. The recogniser and
// utkinect-stream's fixed windows read a model's probabilities by this one rule.
std::size_t weighted_leader(const std::vector<double>& probabilities, int none_index,
                            double none_weight);

// The decision for one input frame.
struct StreamDecision {
  std::size_t frame = 0;  // the frame's index in the stream (0-based, dropped frames counted)
  int label = -1;         // dataset label (Model::class_labels), -1: none
  std::string name;       // its class name, "none" for none
  // The label's probability in the evidence; for none, the none class's when the model has one,
  // else 1 - the leader's.
  double score = 0;
  bool dropped = false;  // the frame was not usable (no skeleton, not finite, degenerate): the
                         // decision repeats the previous one
};

// An action the recogniser has closed: frames [start, end] (inclusive, stream indices).
struct StreamSegment {
  std::size_t start = 0, end = 0;
  int label = -1;
  std::string name;
  double score = 0;  // the label's mean probability over the frames it was current
};

class StreamRecogniser {
 public:
  // Requires: a pyramid model (gg and som models classify whole sequences only) whose
  // preprocessing has attention none and dynamics_order 0 (canonical_side is decided window by
  // window, over the window's frames); params pass validate(); windows
  // given, or the model holds length_percentiles. Keeps a reference to `model`, which must
  // outlive the recogniser. Throws std::invalid_argument otherwise.
  StreamRecogniser(const Model& model, StreamParams params = {});

  // One frame: 3J values in the model topology's layout (metres). A frame holding a NaN or an
  // infinity, every coordinate 0 (tracking lost) or a value at or above 1e9 in magnitude (a
  // sentinel) is dropped, as loading drops it, and the stream goes on. Returns the decisions that
  // became final with it: a frame's motion needs the next motion_lag frames, so decisions come
  // motion_lag kept frames late (finish() gives the rest). Throws std::invalid_argument for a
  // frame of the wrong size; the recogniser is then unchanged.
  std::vector<StreamDecision> push(const double* frame, std::size_t values);
  std::vector<StreamDecision> push(const std::vector<double>& frame) {
    return push(frame.data(), frame.size());
  }
  // The end of the stream: the remaining decisions (each frame's motion then repeats the last
  // frame, as a sequence's end does), and the open segment is closed. The recogniser may then
  // take a new stream (it starts afresh).
  std::vector<StreamDecision> finish();

  // The segments closed since the last call (each once), in order.
  std::vector<StreamSegment> take_segments();

  const StreamParams& params() const { return params_; }
  const std::vector<int>& windows() const { return windows_; }
  std::size_t frames_seen() const { return next_frame_; }
  // The label currently decided (-1: none).
  int current_label() const { return current_; }

 private:
  struct Waiting {  // a pushed frame without its decision yet
    std::size_t frame;
    long kept;  // its index among the kept frames, -1 if dropped
  };
  struct Member {  // one model of an ensemble: its activities over the last frames
    const Model* model;
    // per kept frame: posture, then motion, then hand map activity (pyramid.hand_map)
    std::deque<std::vector<double>> activity;
    std::deque<std::vector<double>> mirror_activity;  // the same of its mirror (canonical_side)
  };
  struct KeptFrame {  // a kept frame's features, and with canonical_side its mirror's and raw
    std::vector<float> features, mirrored;
    std::vector<double> raw;
  };
  void drain(bool final, std::vector<StreamDecision>& out);
  void process(std::size_t kept);
  void decide(std::size_t frame, std::vector<StreamDecision>& out);
  std::vector<double> evidence();
  void close_segment(std::size_t end);
  void relabel(StreamSegment& s) const;
  void reset();
  const KeptFrame& kept_frame(std::size_t kept) const;
  std::vector<double> activity_row(const Model& model, const std::vector<float>& x,
                                   const std::vector<float>& next,
                                   const std::vector<float>& prev) const;
  bool window_mirrored(std::size_t len) const;

  const Model& model_;
  StreamParams params_;
  Preprocessor pre_;
  std::vector<int> windows_;
  std::size_t longest_ = 0;
  int none_index_ = -1;  // model class of none_class, or -1
  int lag_ = 0;
  std::vector<Member> members_;
  // canonical_side: each window whose left side dominates is scored by its frames' mirror
  // images' activities, as Model::predict would score it as a sequence.
  bool sided_ = false;
  std::vector<int> partners_;
  // pyramid.hand_map: the arms a member's hand map sees (every member's, from the topology).
  ArmJoints arms_;
  // Running state of one stream.
  std::size_t next_frame_ = 0;  // index the next pushed frame gets
  double size_sum_ = 0, size_weight_ = 0;
  std::deque<Waiting> waiting_;
  std::deque<KeptFrame> features_;              // the last kept frames (for motion)
  std::deque<std::vector<double>> raw_window_;  // canonical_side: the raw frames of the activities
  std::size_t kept_total_ = 0;                  // kept frames pushed
  std::size_t processed_ = 0;                   // kept frames decided
  std::vector<double> last_evidence_;
  int current_ = -1, candidate_ = -1, candidate_count_ = 0;
  std::size_t candidate_since_ = 0;
  double current_score_sum_ = 0;
  std::size_t current_frames_ = 0, current_start_ = 0;
  StreamDecision last_;
  std::vector<StreamSegment> closed_;
  // relabel: the last usable frames as pushed (stream index, values), and the segment closed
  // last, held back until the next one shows whether it continues it.
  std::deque<std::pair<std::size_t, std::vector<double>>> recent_;
  std::size_t recent_limit_ = 0;
  bool pending_ = false;
  StreamSegment pending_segment_;
};

// ---- Training and test material from recordings ------------------------------------------------

// What a stream model learns from: every labelled action of the recordings, and each stretch
// without one (before the first action, between two, after the last) cut into consecutive pieces
// as long as the recording's median action (the last piece of a stretch kept only if at least
// half that long, and at least 2 frames), labelled `none_label`, so that the model has a class for
// "no action". Subjects are the recordings'. Requires: none_label >= 0.
std::vector<OwnedLabelledFrames> stream_training_set(
    const std::vector<const Recording*>& recordings, int none_label);

// A synthetic recording (for datasets of segmented sequences only): the sequences one after
// another in the order given, without gaps, each an action of the result. Requires: sequences
// not empty, one column count.
Recording concatenate_sequences(const std::vector<const Sequence*>& sequences, std::string id);

}  // namespace hgg
