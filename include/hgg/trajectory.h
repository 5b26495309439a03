// The pyramid's trajectory layer (pyramid.trajectories, docs/MODEL.md): each training sequence
// kept as its path over the growing grids, one posture-map winner and one motion-map winner per
// frame, and a new sequence compared with them by dynamic time warping on the distances between
// the winners' weight vectors. The pyramid pools what a sequence holds and loses most of its
// order (its read-out keeps the whole sequence alone in most runs); the trajectories keep the
// order, aligned whatever the speed. Each class's nearest trajectory joins the read-out's
// calibrated log-probabilities with a weight chosen on the read-out's own subject-grouped folds,
// where a weight of 0 (the read-out alone) is one of the candidates.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "hgg/map.h"
#include "hgg/readout.h"

namespace hgg {

// Euclidean distances between the neurons of up to two maps, for the frame costs of
// trajectory_dtw: a frame's cost against another is the distance between their posture winners'
// weight vectors plus, with a motion map, the distance between their motion winners' times
// motion_weight (pyramid.trajectory_motion_weight).
struct TrajectoryTables {
  std::vector<float> posture, motion;  // n x n, row-major
  int posture_neurons = 0, motion_neurons = 0;
};
// Requires: posture.size() >= 1; motion empty (size 0) for a model without a motion map;
// motion_weight >= 0 and finite (1: the motion table the distances themselves, bit for bit).
// feature_scale (pyramid.trajectory_joint_weights), empty or one factor per posture feature:
// every distance is between the weight vectors with each feature multiplied by its factor; the
// motion map's features the same factors (twice over when its input is twice the posture's,
// pyramid.motion_posture). Empty: the plain distances, bit for bit.
TrajectoryTables trajectory_tables(const NeuronGrid& posture, const NeuronGrid& motion,
                                   double motion_weight = 1,
                                   const std::vector<float>& feature_scale = {});
// The factors trajectory_tables weighs features with: each joint's weight
// (TrajectoryMemory::joint_weights) three times, one per coordinate. Requires: dim == 3 x
// joint_weights.size() (std::invalid_argument otherwise); empty weights give no factors.
std::vector<float> joint_feature_scale(const std::vector<double>& joint_weights, int dim);

// One sequence's path: per frame its posture winner and (with a motion map) its motion winner.
struct TrajectoryView {
  const int* posture = nullptr;
  const int* motion = nullptr;  // null without a motion map
  std::size_t frames = 0;
};

// A sequence as the alignments see it: for each of its frames, its cost against every neuron of
// each map (frames x neurons, row-major), so that a frame's cost against a stored path's frame
// is two look-ups: posture[i][b.posture[j]] + motion[i][b.motion[j]].
struct TrajectoryQuery {
  std::vector<float> posture, motion;  // motion empty without a motion map
  std::size_t frames = 0;
  int posture_neurons = 0, motion_neurons = 0;
};
// A stored path as a query: each frame's row of the tables for its winners (the distance between
// the winners' weight vectors). Requires: a non-empty path whose winners are within the tables.
TrajectoryQuery query_from_path(const TrajectoryView& path, const TrajectoryTables& t);
// A sequence's own frames as a query (pyramid.trajectory_frames): each frame's Euclidean
// distance to every neuron, its postures x (frames x dim) against the posture map and its
// motion m against the motion map (motion null, or an empty map: postures alone) times
// motion_weight, so that the new sequence is not quantised, only the stored paths. Requires:
// frames >= 1.
TrajectoryQuery query_from_frames(const NeuronGrid& posture_map, const float* x,
                                  const NeuronGrid& motion_map, const float* m, std::size_t frames,
                                  double motion_weight = 1);

// The least total frame cost over monotone, continuous alignments of q with b that match first
// to first and last to last frames, divided by q.frames + b.frames (as dtw_distance normalises).
// With `threshold` >= 0: +infinity as soon as no alignment can end at or below it (every
// cell of a row of the cumulative costs above threshold x (n + m)), so that a search for the
// nearest needs to finish only the alignments that can win. Requires: both non-empty, b's
// winners within q's rows.
// With `band` > 0 (pyramid.trajectory_band) only the cells of band_columns are used.
double trajectory_dtw(const TrajectoryQuery& q, const TrajectoryView& b, double threshold = -1,
                      double band = 0);
// The same for two stored paths: trajectory_dtw(query_from_path(a, t), b, threshold, band).
double trajectory_dtw(const TrajectoryView& a, const TrajectoryView& b, const TrajectoryTables& t,
                      double threshold = -1, double band = 0);

// The columns [lo, hi] of row i (of n) that an alignment with a path of m frames may use under a
// band (a Sakoe-Chiba window) about the straight line from the first cell to the last: the
// columns within r of i (m - 1) / (n - 1), r the band times the longer length, at least that
// slope and at least 1, so that a monotone, continuous alignment always exists and a row is
// never empty. band 0 (or n = 1): every column. Requires: n, m >= 1, i < n, band >= 0.
struct BandColumns {
  std::size_t lo = 0, hi = 0;
};
BandColumns band_columns(std::size_t i, std::size_t n, std::size_t m, double band);

// The trajectory layer a fitted pyramid model holds.
struct TrajectoryMemory {
  std::vector<int> posture, motion;  // every stored sequence's winners, one after another
  std::vector<std::size_t> starts;   // sequence i is frames [starts[i], starts[i + 1])
  std::vector<int> classes;          // per sequence: its class, an index into the read-out's
  int class_count = 0;               // the read-out's classes
  // Fused score of class c: log p_c (the read-out's calibrated probability) - weight x
  // d_c / scale, d_c the class's least trajectory_dtw to the sequence.
  double weight = 0;
  double scale = 1;
  // d_c is the mean of the class's `neighbours` least distances (of all it has, when it has
  // fewer), so that one near path of another class does not outweigh several of the right one:
  // pyramid.trajectory_neighbours, set from the parameters on fitting and loading; 1: the least.
  int neighbours = 1;
  // The alignments' band (pyramid.trajectory_band), set from the parameters on fitting and
  // loading; 0: none.
  double band = 0;
  // Per stored path, the radius its distances are divided by (pyramid.trajectory_radius: its
  // least distance to a path of another class), empty: none (every radius 1).
  std::vector<double> radius;
  // pyramid.trajectory_joint_weights: per joint, the weight its coordinates get in the tables
  // (empty: none); in the file, since the tables are not.
  std::vector<double> joint_weights;
  Calibration calibration;  // of the fused scores, fitted on the held-out rows
  TrajectoryTables tables;  // from the model's maps: recomputed on loading, never saved

  std::size_t sequences() const { return starts.size() > 0 ? starts.size() - 1 : 0; }
  bool empty() const { return sequences() == 0; }
  TrajectoryView view(std::size_t i) const;
  // Per class, the least distance from `query` to the stored sequences of that class (+infinity
  // for a class with none), leaving out sequence i where exclude[i] is non-zero (exclude empty:
  // none left out); with neighbours k > 1 the mean of the class's k least. Each is the least
  // trajectory_dtw bit for bit (the mean of those), each path's divided by its radius where
  // `radius` is not empty; the alignments run sixteen paths at a time
  // in vector lanes. Throws std::invalid_argument for an empty query or path, or
  // a query of more than 2^31 frames x neurons.
  std::vector<double> class_distances(const TrajectoryQuery& query,
                                      const std::vector<char>& exclude = {}) const;
  // Per class its k least distances, ascending (+infinity past the paths it has): class c's at
  // [c k, c k + k). class_distances is their mean over the finite ones. Requires: k >= 1.
  std::vector<double> class_nearest(const TrajectoryQuery& query, const std::vector<char>& exclude,
                                    int k) const;
  // The fused scores from the read-out's scores (its classes' order) and class_distances.
  std::vector<double> fused_scores(const std::vector<double>& readout_scores,
                                   const Calibration& readout_calibration,
                                   const std::vector<double>& distances) const;
};

// The weights the fit chooses among: 0 (the read-out alone), 1/4, 1/2, 1, 2, ..., 128 (the
// paths all but alone).
const std::vector<double>& trajectory_weight_candidates();

// What choosing the weight measured: the held-out accuracy of each candidate.
struct TrajectoryChoice {
  std::vector<double> accuracy;  // per trajectory_weight_candidates() entry, at `neighbours`
  // With by_log_loss: each candidate's least held-out mean log-loss, at `neighbours`.
  std::vector<double> log_loss;
  double weight = 0;
  int neighbours = 1;  // the chosen (or fixed) memory.neighbours
  double band = 0;     // the chosen (or fixed) memory.band
};

// Chooses memory.weight on held-out rows: row r's read-out scores (held_out_scores, rows x
// class_count, row-major, from a read-out fitted without r's fold) fused with the distances of
// query_of(r) to the stored sequences of other folds (sequence r is row r; fold[j] is sequence
// j's fold), the weight of highest accuracy winning (ties: the smaller). Sets scale to the
// median over rows of their nearest class's distance, and the fused scores' calibration.
// Requires: labels (class indices) one per row; memory's first labels.size() sequences the
// rows', any after them (pyramid.trajectory_mirror's mirror images) of the folds fold gives, one
// per stored sequence; query_of callable from several threads at once. OpenMP over rows
// (threads 0: all cores); the result does not depend on the threads. With max_neighbours > 0
// (pyramid.choose_trajectory_neighbours) memory.neighbours is chosen with the weight among 1 ..
// max_neighbours, the pair of highest accuracy winning (ties: fewer neighbours, then the
// smaller weight), from one alignment of each row with each path; 0: memory.neighbours as it is.
// With by_log_loss (pyramid.trajectory_weight_loss) the candidate of least mean log-loss of its
// fused scores wins instead, each candidate at its own best temperature (softmax(f / T), T in
// [1e-3, 1e3]; the same ties), so that how far the right class leads counts, not only whether it
// does. With choose_band (pyramid.choose_trajectory_band) memory.band is chosen with them
// between 0 (no band, tried first, so that ties keep it) and memory.band as it is set. With
// radius (pyramid.trajectory_radius) a row of fold f meets the other folds' paths with their
// radii among themselves (trajectory_radii over the paths outside f), and memory.radius ends as
// every path's radius from all the others; without it memory.radius ends empty. With
// prototypes > 0 (pyramid.trajectory_prototypes) a row of fold f meets only the prototypes of
// the other folds' paths (trajectory_prototypes over the paths outside f, at that share), and
// memory ends holding the prototypes of all its paths (memory_subset); not with radius.
TrajectoryChoice choose_trajectory_weight(
    TrajectoryMemory& memory, const std::function<TrajectoryQuery(std::size_t)>& query_of,
    const std::vector<double>& held_out_scores, const Calibration& readout_calibration,
    const std::vector<int>& labels, const std::vector<int>& fold, int threads = 0,
    int max_neighbours = 0, bool by_log_loss = false, bool choose_band = false, bool radius = false,
    double prototypes = 0);

// The trajectory layer's own self-organising layer (pyramid.trajectory_prototypes): the stored
// paths each class keeps as its prototypes, a median self-organising map over the class's paths
// (among those with use[j] non-zero; use empty: all) whose neurons are paths, so that a class is
// remembered by its typical executions rather than every one. Class c's m paths get
// max(1, round(share x m)) neurons on a line, the first the class's medoid (least summed
// trajectory_dtw to the others, at the memory's band), each next the path furthest from those
// chosen; then eight batch epochs, each path's winner its nearest neuron (ties: the first) and
// each neuron's new path the one of least summed distance to the class's paths weighted by a
// Gaussian of their winners' distance along the line, its width from a quarter of the line
// down to 0.3 (the last epochs a k-medoids step). Returns the kept paths' indices, ascending,
// each once. share >= 1 (or a class of one path): every path. OpenMP over paths for the
// distances; the result does not depend on the threads. Requires: share > 0.
std::vector<std::size_t> trajectory_prototypes(const TrajectoryMemory& memory,
                                               const std::vector<char>& use, double share,
                                               int threads = 0);
// The memory holding only the paths `keep` lists (their winners, classes and radii, in that
// order), every other field as it is.
TrajectoryMemory memory_subset(const TrajectoryMemory& memory,
                               const std::vector<std::size_t>& keep);

// Each stored path's radius (TrajectoryMemory::radius): its least trajectory_dtw (at the memory's
// band) to a stored path of another class, among the paths j with use[j] non-zero (use empty:
// all); a radius of 0 becomes the least positive one, and a path with no such neighbour gets the
// median of the others' (1 when none has one). OpenMP over paths; the result does not depend
// on the threads.
std::vector<double> trajectory_radii(const TrajectoryMemory& memory, const std::vector<char>& use,
                                     int threads = 0);

}  // namespace hgg
