// A dataset in memory: topology, classes, sequences, and the record of what loading dropped.
#pragma once

#include <string>
#include <vector>

#include "hgg/skeleton.h"

namespace hgg {

// One thing loading did to the data that a user should know about.
struct DropRecord {
  enum class Kind {
    frames_dropped,    // some frames of a sequence were removed; `frames` says how many
    sequence_skipped,  // the whole sequence is not in the dataset
    note,              // nothing removed, but the data is unusual (e.g. overlapping segments)
  };
  Kind kind = Kind::note;
  std::string sequence_id;
  std::string file;
  std::string reason;  // short and stable, e.g. "all-zero frame"; used to aggregate reports
  int frames = 0;
  std::string detail;  // free text, e.g. which frame numbers
  int label = -1;      // the sequence's label when known, so subsets keep their own drops
};
const char* drop_kind_name(DropRecord::Kind kind);

// A labelled stretch of a stream of frames: rows [start, end], inclusive.
struct LabelledSegment {
  std::size_t start = 0, end = 0;
  int label = -1;  // 0-based index into the dataset's class_names
  bool operator==(const LabelledSegment&) const = default;
};

// A continuous recording holding several actions, with gaps between them (UTKinect's joint
// files; online recognition, stream.h).
struct Recording {
  std::string id;  // e.g. "s01_e01"
  int subject = 0, repetition = 0;
  Frames frames;                         // T x 3J, metres, every usable row of the file in order
  std::vector<int> source_frames;        // frame number (or index) of each row in the file
  std::vector<LabelledSegment> actions;  // where the labelled actions are, in rows of `frames`
  std::string source;                    // file it was read from
};

struct Dataset {
  std::string name;                      // "msr", "utkinect", "florence" or "generic"
  Topology topology;                     // in the units of the data in memory (metres)
  std::string file_units;                // units of the source files, e.g. "mm"
  std::vector<std::string> class_names;  // label i has name class_names[i]
  std::vector<Sequence> sequences;
  std::vector<DropRecord> drops;
  int files_read = 0;  // source files (or segments) considered
};

// Requires: the cleaning parameters below. Applies them to one raw sequence in place and
// appends what was dropped to `drops`. Returns false (and records a sequence_skipped) when
// fewer than `min_frames` frames remain: the caller must then leave the sequence out.
struct CleanParams {
  bool drop_all_zero = true;    // tracking lost: every coordinate exactly 0
  bool drop_non_finite = true;  // NaN or Inf anywhere in the frame
  double sentinel_abs = 1e9;    // |value| at or above this is a sentinel (MSR screen: 2.147e9)
  int min_frames = 2;
};
bool clean_sequence(Sequence& sequence, const CleanParams& params, std::vector<DropRecord>& drops);

// After a reader converted coordinates to metres: records the file units and makes the
// dataset's topology say metres (metric units only; "screen" and other units stay as they are).
void mark_converted_to_metres(Dataset& dataset);

// Action subsets. `spec` is a subset name known to the dataset (MSR: P1, P2, AS1, AS2, AS3,
// cvpr12, all) or an explicit list of 1-based action ids such as "1,3,10-12".
// Requires: for cvpr12, `cvpr12_names` holds the sequence names of that list.
// Ensures: a dataset holding only the sequences of the subset, and only the drops that concern
// them (or sequences of the subset's classes that loading skipped).
// Throws std::invalid_argument for an unknown name or an id out of range.
// Pass an rvalue to move the kept sequences instead of copying them.
Dataset select_subset(Dataset dataset, const std::string& spec,
                      const std::vector<std::string>& cvpr12_names = {});

// The action ids (1-based) of a named or explicit subset of a dataset with `class_count` classes.
std::vector<int> subset_action_ids(const std::string& dataset_name, const std::string& spec,
                                   int class_count);

// Names of the subsets `select_subset` knows for a dataset, for --help and error messages.
std::vector<std::string> subset_names(const std::string& dataset_name);

}  // namespace hgg
