// Evaluation protocols (docs/PROTOCOLS.md §2) and scores: splits as lists of sequence ids,
// accuracy, per-class accuracy and confusion matrices.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "hgg/dataset.h"

namespace hgg {

struct Fold {
  std::vector<std::string> train, test;  // sequence ids
  // rand25-cv10 only: the held-out tenth of the non-test sequences that selects among the
  // fold models (never used for training or for the reported score).
  std::vector<std::string> validation;
};

// A split: everything needed to repeat a run's data selection exactly.
struct Split {
  std::string dataset, subset, protocol;
  std::uint64_t seed = 0;
  std::vector<Fold> folds;
};

// rand25: class-stratified, round(25%) of each class's sequences for test (seeded).
// rand25-cv10: the rand25 test set in every fold, and the other 75% dealt class by class into
// ten parts; fold i validates on part i and trains on the other nine.
// cs: subjects 1,3,5,7,9 train, 2,4,6,8,10 test. loso: one fold per subject.
// cs-all: one fold per way of choosing half of the subjects (rounded down) for training,
// C(10,5) = 252 on the three datasets, in lexicographic order of the training subjects.
// Requires: a dataset with sequences. Throws std::invalid_argument for an unknown protocol.
Split make_split(const Dataset& dataset, const std::string& subset, const std::string& protocol,
                 std::uint64_t seed);
std::vector<std::string> protocol_names();

// The sequences of `ids`, in the order given. Throws std::invalid_argument naming an id that
// is not in the dataset.
std::vector<const Sequence*> select(const Dataset& dataset, const std::vector<std::string>& ids);

struct Scores {
  std::vector<int> labels;                   // dataset labels, the rows/columns of the matrix
  std::vector<std::vector<long>> confusion;  // [true][predicted]
  long correct = 0, total = 0;
  double accuracy() const { return total ? static_cast<double>(correct) / total : 0.0; }
  // Per true class: correct / count (NaN-free: 0 for a class with no samples).
  std::vector<double> per_class_accuracy() const;
};
// `labels` lists the classes in matrix order; every truth and prediction must be one of them.
Scores score(const std::vector<int>& truth, const std::vector<int>& predicted,
             const std::vector<int>& labels);

// ---- Segmentation of streams (online recognition, stream.h) ----------------------------------
//
// The metrics of the temporal action segmentation literature. A stream's labels are one per
// frame, -1 meaning no action ("none"); its segments are the actions in it.

// The maximal runs of one label other than -1, in order.
std::vector<LabelledSegment> segments_of(const std::vector<int>& frame_labels);
// Per-frame labels of `frames` frames from segments (later segments overwrite earlier ones where
// they overlap; frames no segment covers are -1). Requires: every segment's end < frames.
std::vector<int> frames_of(const std::vector<LabelledSegment>& segments, std::size_t frames);

// Segmental F1 at an IoU threshold (Lea et al. 2017): each predicted segment, in order, is a
// true positive when its IoU with the best-overlapping true segment of its label reaches the
// threshold and that true segment was not matched before; otherwise a false positive. True
// segments left unmatched are false negatives. Counts add over streams.
struct F1Counts {
  long true_positives = 0, false_positives = 0, false_negatives = 0;
  F1Counts& operator+=(const F1Counts& o);
  double f1() const;  // percent; 0 when there is nothing to count
};
F1Counts segmental_f1(const std::vector<LabelledSegment>& truth,
                      const std::vector<LabelledSegment>& predicted, double iou_threshold);
// Edit score: 100 x (1 - Levenshtein distance between the two segment label sequences / the
// longer one's length); 100 when both are empty.
double edit_score(const std::vector<LabelledSegment>& truth,
                  const std::vector<LabelledSegment>& predicted);
// For each true segment, the frames from its start to the first frame inside it whose decided
// label is its label; -1 when no frame of it is. Requires: decided has an entry for every frame
// of every segment.
std::vector<long> detection_delays(const std::vector<LabelledSegment>& truth,
                                   const std::vector<int>& decided);

}  // namespace hgg
