#include "hgg/stream.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "hgg/activity_pyramid.h"

namespace hgg {

void validate(const StreamParams& p) {
  for (const int w : p.windows)
    if (w < 1 || w > 100000)
      throw std::invalid_argument("stream: every window must be in [1, 100000] frames");
  if (p.stride < 1) throw std::invalid_argument("stream: stride must be >= 1");
  if (p.min_frames < 1) throw std::invalid_argument("stream: min_frames must be >= 1");
  if (!(p.none_threshold >= 0 && p.none_threshold < 1))
    throw std::invalid_argument("stream: none_threshold must be in [0, 1)");
  if (!(p.none_weight >= 0 && std::isfinite(p.none_weight)))
    throw std::invalid_argument("stream: none_weight must be finite and >= 0");
  if (!(p.confident == 0 || (p.confident > p.none_threshold && p.confident <= 1)))
    throw std::invalid_argument(
        "stream: confident must be 0 (off) or in (none_threshold, 1]: the probability a "
        "leading label needs to become current at once");
  if (p.size_horizon < 1) throw std::invalid_argument("stream: size_horizon must be >= 1");
  if (p.segment_shift < -1) throw std::invalid_argument("stream: segment_shift must be >= -1");
  if (!(p.shift_fraction >= 0 && p.shift_fraction <= 2))
    throw std::invalid_argument("stream: shift_fraction must be in [0, 2] (of the median window)");
}

namespace {

const Model& require_streamable(const Model& model) {
  if (model.params.architecture != Architecture::pyramid)
    throw std::invalid_argument(fmt::format(
        "stream: a {} model classifies whole sequences only; streaming needs a pyramid model "
        "(hgg train's default architecture)",
        architecture_name(model.params.architecture)));
  const PreprocessParams& pre = model.params.preprocess;
  if (pre.attention != AttentionMode::none || pre.dynamics_order != 0)
    throw std::invalid_argument(
        "stream: the model's preprocessing looks at whole sequences (attention or dynamics): "
        "streaming needs preprocess.attention = none and preprocess.dynamics_order = 0");
  if (model.params.pyramid.side_view || model.params.pyramid.side_blend)
    throw std::invalid_argument(fmt::format(
        "stream: the model's read-out sees each sequence's side view (pyramid.{}), which the "
        "stream recogniser does not score: train with it false",
        model.params.pyramid.side_view ? "side_view" : "side_blend"));
  if (model.params.pyramid.motion_posture > 0)
    throw std::invalid_argument(
        "stream: the model's motion map sees postures too (pyramid.motion_posture), which the "
        "stream recogniser does not score: train with it 0");
  for (const Model& member : model.members)
    if (member.params.pyramid.motion_lag != model.params.pyramid.motion_lag)
      throw std::invalid_argument(fmt::format(
          "stream: the ensemble's members have motion lags {} and {} "
          "(pyramid.ensemble_lag_spread), and the stream recogniser computes one motion a "
          "frame: train with it 0",
          model.params.pyramid.motion_lag, member.params.pyramid.motion_lag));
  if (model.params.pyramid.segment_motion > 0)
    throw std::invalid_argument(
        "stream: the model cuts its halves and quarters by motion (pyramid.segment_motion), "
        "which the stream recogniser does not score: train with it 0");
  return model;
}

// The usable frames of a stream are the ones loading keeps (CleanParams' defaults).
bool unusable(const double* f, std::size_t n) {
  bool all_zero = true;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(f[i]) || std::abs(f[i]) >= 1e9) return true;
    all_zero = all_zero && f[i] == 0;
  }
  return all_zero;
}

// The frame steps of the model's preprocessing; the canonical side is the recogniser's own,
// decided over each window.
PreprocessParams frame_steps(PreprocessParams p) {
  p.canonical_side = false;
  return p;
}

}  // namespace

StreamRecogniser::StreamRecogniser(const Model& model, StreamParams params)
    : model_(require_streamable(model)),
      params_(std::move(params)),
      pre_(model.topology, frame_steps(model.params.preprocess), model.preprocess_stats) {
  sided_ = model.params.preprocess.canonical_side && has_sides(model.topology);
  if (sided_) partners_ = mirror_partners(model.topology);
  validate(params_);
  windows_ = params_.windows;
  if (windows_.empty()) {
    if (model.length_percentiles.size() != 5)
      throw std::invalid_argument(
          "stream: the model file does not say how long its training sequences were (written "
          "before hgg kept it): give the windows (--windows)");
    windows_ = {model.length_percentiles[0], model.length_percentiles[1],
                model.length_percentiles[2]};
  }
  std::sort(windows_.begin(), windows_.end());
  windows_.erase(std::unique(windows_.begin(), windows_.end()), windows_.end());
  longest_ = static_cast<std::size_t>(windows_.back());
  if (params_.segment_shift < 0)
    params_.segment_shift =
        static_cast<int>(params_.shift_fraction * windows_[windows_.size() / 2]);
  for (std::size_t c = 0; c < model.class_names.size(); ++c)
    if (model.class_names[c] == params_.none_class) none_index_ = static_cast<int>(c);
  lag_ = model.params.pyramid.motion ? model.params.pyramid.motion_lag : 0;
  recent_limit_ = params_.relabel ? std::max<std::size_t>(8 * longest_, 64) : 0;
  members_.push_back({&model, {}});
  for (const Model& member : model.members) members_.push_back({&member, {}});
  const auto hands = [](const Member& m) { return m.model->params.pyramid.hand_map > 0; };
  // The arms as the first model with a hand map sees them (pyramid.choose_hand_map may leave
  // others without; pyramid.hand_other is the same for all that have one).
  const auto with_hands = std::find_if(members_.begin(), members_.end(), hands);
  if (with_hands != members_.end())
    arms_ = arm_joints(model.topology, with_hands->model->params.pyramid);
  for (const Member& m : members_)
    if (m.model->layer1.dim() != pre_.feature_count() ||
        (m.model->params.pyramid.motion && m.model->motion_map.dim() != pre_.feature_count()) ||
        (hands(m) && m.model->hand_map.dim() != arms_.dim()))
      throw std::invalid_argument("stream: the model's maps do not match its preprocessing");
  reset();
}

void StreamRecogniser::reset() {
  next_frame_ = 0;
  size_sum_ = size_weight_ = 0;
  waiting_.clear();
  features_.clear();
  kept_total_ = 0;
  processed_ = 0;
  raw_window_.clear();
  for (Member& m : members_) {
    m.activity.clear();
    m.mirror_activity.clear();
  }
  last_evidence_.clear();
  current_ = candidate_ = -1;
  candidate_count_ = 0;
  candidate_since_ = 0;
  current_score_sum_ = 0;
  current_frames_ = current_start_ = 0;
  last_ = StreamDecision{};
  last_.name = "none";
  recent_.clear();
  pending_ = false;
}

std::vector<StreamDecision> StreamRecogniser::push(const double* frame, std::size_t values) {
  const auto expected = static_cast<std::size_t>(model_.topology.feature_count());
  if (values != expected)
    throw std::invalid_argument(fmt::format(
        "stream: a frame of {} values; the model's topology ({} joints) needs {} (x y z each)",
        values, model_.topology.joint_count(), expected));
  const std::size_t index = next_frame_++;
  KeptFrame kept;
  std::vector<float>& features = kept.features;
  if (!unusable(frame, values)) {
    Frames f(1, static_cast<Eigen::Index>(values));
    for (std::size_t i = 0; i < values; ++i) f(0, static_cast<Eigen::Index>(i)) = frame[i];
    // canonical_side: the mirror image goes through the same steps at the same size.
    EgoResult mirror_framed;
    if (sided_) mirror_framed = pre_.in_frame(mirror_frames(f, partners_, pre_.mirror_vertical()));
    EgoResult framed = pre_.in_frame(f);
    double size = 1;
    if (framed.frames.rows() == 1 && model_.params.preprocess.scale == ScaleMode::body) {
      const double own = body_size(framed.frames, model_.topology);
      if (own >= model_.params.preprocess.ego_params.epsilon && std::isfinite(own)) {
        const double keep = 1.0 - 1.0 / params_.size_horizon;
        size_sum_ = keep * size_sum_ + own;
        size_weight_ = keep * size_weight_ + 1;
      }
      size = size_weight_ > 0 ? size_sum_ / size_weight_ : 0;
    }
    const auto to_floats = [](const Frames& row, std::vector<float>& out) {
      out.resize(static_cast<std::size_t>(row.cols()));
      for (Eigen::Index i = 0; i < row.cols(); ++i)
        out[static_cast<std::size_t>(i)] = static_cast<float>(row(0, i));
    };
    const Preprocessed p = pre_.in_stream(std::move(framed), size);
    if (p.features.rows() == 1) {
      to_floats(p.features, features);
      if (sided_) {
        const Preprocessed m = pre_.in_stream(std::move(mirror_framed), size);
        if (m.features.rows() == 1)
          to_floats(m.features, kept.mirrored);
        else
          kept.mirrored = features;  // not expected: a mirror keeps what its original keeps
        kept.raw.assign(frame, frame + values);
      }
    }
  }
  if (features.empty()) {
    waiting_.push_back({index, -1});
  } else {
    if (recent_limit_ > 0) {
      recent_.emplace_back(index, std::vector<double>(frame, frame + values));
      if (recent_.size() > recent_limit_) recent_.pop_front();
    }
    features_.push_back(std::move(kept));
    waiting_.push_back({index, static_cast<long>(kept_total_)});
    ++kept_total_;
  }
  std::vector<StreamDecision> out;
  drain(false, out);
  return out;
}

std::vector<StreamDecision> StreamRecogniser::finish() {
  std::vector<StreamDecision> out;
  drain(true, out);
  if (current_ >= 0 && next_frame_ > 0) close_segment(next_frame_ - 1);
  if (pending_) closed_.push_back(pending_segment_);
  reset();
  return out;
}

std::vector<StreamSegment> StreamRecogniser::take_segments() {
  std::vector<StreamSegment> out;
  out.swap(closed_);
  return out;
}

// features_ holds the kept frames from index kept_total_ - features_.size() on.
const StreamRecogniser::KeptFrame& StreamRecogniser::kept_frame(std::size_t k) const {
  return features_[k - (kept_total_ - features_.size())];
}

void StreamRecogniser::drain(bool final, std::vector<StreamDecision>& out) {
  while (!waiting_.empty()) {
    const Waiting w = waiting_.front();
    if (w.kept < 0) {  // a dropped frame: the previous decision stands
      StreamDecision d = last_;
      d.frame = w.frame;
      d.dropped = true;
      out.push_back(d);
      waiting_.pop_front();
      continue;
    }
    const auto k = static_cast<std::size_t>(w.kept);
    if (!final && k + static_cast<std::size_t>(lag_) >= kept_total_) break;
    process(k);
    decide(w.frame, out);
    waiting_.pop_front();
    // Frames no later motion needs: those before k + 1 - lag.
    const std::size_t needed_from = k + 1 >= static_cast<std::size_t>(lag_) ? k + 1 - lag_ : 0;
    while (!features_.empty() && kept_total_ - features_.size() < needed_from)
      features_.pop_front();
  }
}

// One model's activities for a frame x whose motion runs from prev to next.
std::vector<double> StreamRecogniser::activity_row(const Model& model, const std::vector<float>& x,
                                                   const std::vector<float>& next,
                                                   const std::vector<float>& prev) const {
  const auto n1 = static_cast<std::size_t>(model.layer1.size());
  const auto n2 = model.params.pyramid.motion ? static_cast<std::size_t>(model.motion_map.size())
                                              : std::size_t{0};
  const auto n3 = model.params.pyramid.hand_map > 0
                      ? hand_activity_width(model.params.pyramid, model.hand_map)
                      : std::size_t{0};
  std::vector<double> row(n1 + n2 + n3);
  soft_activity(model.layer1, x.data(), model.params.pyramid.temperature, row.data());
  if (n3 > 0) {  // the frame's two arms, as Model::predict sees them
    const auto arms = hand_inputs(x.data(), 1, static_cast<int>(x.size()), arms_);
    const auto a = hand_activities(model.hand_map, arms.data(), 1, model.hand_temperature,
                                   model.params.pyramid.hand_pairs ? &arms_ : nullptr);
    std::copy(a.begin(), a.end(), row.begin() + static_cast<long>(n1 + n2));
  }
  if (n2 > 0) {
    const double gain = model.params.pyramid.motion_gain;
    std::vector<float> motion(x.size());
    for (std::size_t i = 0; i < x.size(); ++i)
      motion[i] = static_cast<float>((static_cast<double>(next[i]) - prev[i]) * gain);
    soft_activity(model.motion_map, motion.data(), model.motion_temperature, row.data() + n1);
  }
  return row;
}

void StreamRecogniser::process(std::size_t k) {
  const auto l = static_cast<std::size_t>(lag_);
  const KeptFrame& x = kept_frame(k);
  const KeptFrame& next = kept_frame(std::min(k + l, kept_total_ - 1));
  const KeptFrame& prev = kept_frame(k >= l ? k - l : 0);
  for (Member& m : members_) {
    m.activity.push_back(activity_row(*m.model, x.features, next.features, prev.features));
    if (m.activity.size() > longest_) m.activity.pop_front();
    if (sided_) {
      m.mirror_activity.push_back(activity_row(*m.model, x.mirrored, next.mirrored, prev.mirrored));
      if (m.mirror_activity.size() > longest_) m.mirror_activity.pop_front();
    }
  }
  if (sided_) {
    raw_window_.push_back(x.raw);
    if (raw_window_.size() > longest_) raw_window_.pop_front();
  }
  ++processed_;
}

// canonical_side: whether the last `len` frames' left side dominates, as the model decides
// for a sequence of those frames.
bool StreamRecogniser::window_mirrored(std::size_t len) const {
  if (!sided_) return false;
  const std::size_t first = raw_window_.size() - len;
  Frames f(static_cast<Eigen::Index>(len), model_.topology.feature_count());
  for (std::size_t t = 0; t < len; ++t)
    for (Eigen::Index c = 0; c < f.cols(); ++c)
      f(static_cast<Eigen::Index>(t), c) = raw_window_[first + t][static_cast<std::size_t>(c)];
  return left_side_dominance(f, model_.topology, partners_) > model_.params.preprocess.side_margin;
}

std::vector<double> StreamRecogniser::evidence() {
  const std::size_t classes = model_.class_labels.size();
  std::vector<double> mean(classes, 0.0);
  std::vector<double> a1, a2, a3, pattern, scores(classes);
  for (const int window : windows_) {
    std::fill(scores.begin(), scores.end(), 0.0);
    const bool mirrored =
        window_mirrored(std::min(static_cast<std::size_t>(window), members_[0].activity.size()));
    for (const Member& m : members_) {
      const Model& model = *m.model;
      const PyramidParams& pp = model.params.pyramid;
      const std::size_t len = std::min(static_cast<std::size_t>(window), m.activity.size());
      const auto n1 = static_cast<std::size_t>(model.layer1.size());
      const auto n2 = pp.motion ? static_cast<std::size_t>(model.motion_map.size()) : 0;
      const auto n3 = pp.hand_map > 0 ? hand_activity_width(pp, model.hand_map) : 0;
      a1.resize(len * n1);
      a2.resize(len * n2);
      a3.resize(len * n3);
      const std::size_t first = m.activity.size() - len;
      for (std::size_t t = 0; t < len; ++t) {
        const std::vector<double>& row = (mirrored ? m.mirror_activity : m.activity)[first + t];
        const auto at = [&](std::size_t k) { return row.begin() + static_cast<long>(k); };
        std::copy(at(0), at(n1), a1.begin() + static_cast<long>(t * n1));
        std::copy(at(n1), at(n1 + n2), a2.begin() + static_cast<long>(t * n2));
        std::copy(at(n1 + n2), row.end(), a3.begin() + static_cast<long>(t * n3));
      }
      const std::size_t p1 = pyramid_size(pp, n1), p2 = n2 > 0 ? pyramid_size(pp, n2) : 0;
      pattern.resize(p1 + p2 + (n3 > 0 ? pyramid_size(pp, n3) : 0));
      pool_activities(a1.data(), len, n1, pp, pattern.data());
      if (n2 > 0) pool_activities(a2.data(), len, n2, pp, pattern.data() + p1);
      if (n3 > 0) pool_activities(a3.data(), len, n3, pp, pattern.data() + p1 + p2);
      if (pattern.size() != static_cast<std::size_t>(model.readout.state().features))
        throw std::invalid_argument("stream: the model's read-out does not match its pyramid");
      const std::vector<double> own = model.readout.scores(pattern.data());
      const auto& own_classes = model.readout.state().classes;
      // A class the read-out never saw scores -inf (as Model::predict has it).
      std::vector<double> full(classes, -std::numeric_limits<double>::infinity());
      for (std::size_t j = 0; j < own_classes.size(); ++j) {
        const auto at = std::lower_bound(model_.class_labels.begin(), model_.class_labels.end(),
                                         own_classes[j]);
        full[static_cast<std::size_t>(at - model_.class_labels.begin())] = own[j];
      }
      for (std::size_t j = 0; j < classes; ++j) scores[j] += full[j];
    }
    for (double& s : scores) s /= static_cast<double>(members_.size());
    const auto p = calibrated_probabilities(scores, model_.readout_calibration());
    for (std::size_t j = 0; j < classes; ++j) mean[j] += p[j];
  }
  for (double& v : mean) v /= static_cast<double>(windows_.size());
  return mean;
}

std::size_t weighted_leader(const std::vector<double>& probabilities, int none_index,
                            double none_weight) {
  const auto weighted = [&](std::size_t j) {
    return static_cast<int>(j) == none_index ? none_weight * probabilities[j] : probabilities[j];
  };
  std::size_t top = 0;
  for (std::size_t j = 1; j < probabilities.size(); ++j)
    if (weighted(j) > weighted(top)) top = j;
  return top;
}

void StreamRecogniser::decide(std::size_t frame, std::vector<StreamDecision>& out) {
  if (last_evidence_.empty() || (processed_ - 1) % static_cast<std::size_t>(params_.stride) == 0)
    last_evidence_ = evidence();
  const std::vector<double>& ev = last_evidence_;
  const int top = static_cast<int>(weighted_leader(ev, none_index_, params_.none_weight));
  const double lead = ev[static_cast<std::size_t>(top)];
  const int leader = (top == none_index_ || lead < params_.none_threshold) ? -1 : top;
  if (leader == current_) {
    candidate_ = current_;
    candidate_count_ = 0;
  } else if (leader == candidate_) {
    ++candidate_count_;
  } else {
    candidate_ = leader;
    candidate_count_ = 1;
    candidate_since_ = frame;
  }
  // confident: clear evidence needs no hysteresis.
  const bool sure = params_.confident > 0 && leader >= 0 && lead >= params_.confident;
  if (candidate_ != current_ && (candidate_count_ >= params_.min_frames || sure)) {
    if (current_ >= 0 && candidate_since_ > 0) close_segment(candidate_since_ - 1);
    current_ = candidate_;
    current_start_ = candidate_since_;
    current_score_sum_ = 0;
    current_frames_ = 0;
    candidate_count_ = 0;
  }
  StreamDecision d;
  d.frame = frame;
  if (current_ >= 0) {
    d.label = model_.class_labels[static_cast<std::size_t>(current_)];
    d.name = model_.class_names[static_cast<std::size_t>(current_)];
    d.score = ev[static_cast<std::size_t>(current_)];
    current_score_sum_ += d.score;
    ++current_frames_;
  } else {
    d.name = "none";
    d.score = none_index_ >= 0 ? ev[static_cast<std::size_t>(none_index_)] : 1.0 - lead;
  }
  last_ = d;
  out.push_back(d);
}

void StreamRecogniser::close_segment(std::size_t end) {
  const auto shift = static_cast<std::size_t>(params_.segment_shift);
  StreamSegment s;
  s.start = current_start_ > shift ? current_start_ - shift : 0;
  s.end = std::max(s.start, end > shift ? end - shift : 0);
  s.label = model_.class_labels[static_cast<std::size_t>(current_)];
  s.name = model_.class_names[static_cast<std::size_t>(current_)];
  s.score = current_frames_ > 0 ? current_score_sum_ / static_cast<double>(current_frames_) : 0;
  current_ = -1;
  if (!params_.relabel) {
    closed_.push_back(s);
    return;
  }
  relabel(s);
  if (s.label < 0) return;  // the model calls the whole segment none
  if (pending_ && pending_segment_.label == s.label && s.start <= pending_segment_.end + 1) {
    pending_segment_.end = std::max(pending_segment_.end, s.end);  // one action, not two
    pending_segment_.score = std::max(pending_segment_.score, s.score);
    return;
  }
  if (pending_) closed_.push_back(pending_segment_);
  pending_segment_ = s;
  pending_ = true;
}

void StreamRecogniser::relabel(StreamSegment& s) const {
  std::vector<const std::vector<double>*> rows;
  for (const auto& [index, values] : recent_)
    if (index >= s.start && index <= s.end) rows.push_back(&values);
  if (rows.empty()) return;  // nothing kept of it: the label it had
  Frames f(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows[0]->size()));
  for (std::size_t t = 0; t < rows.size(); ++t)
    for (std::size_t i = 0; i < rows[t]->size(); ++i)
      f(static_cast<Eigen::Index>(t), static_cast<Eigen::Index>(i)) = (*rows[t])[i];
  Prediction p;
  try {
    p = model_.predict(f);
  } catch (const std::invalid_argument&) {
    return;  // no frame survived preprocessing: the label it had
  }
  const auto c = static_cast<std::size_t>(
      std::find(model_.class_labels.begin(), model_.class_labels.end(), p.label) -
      model_.class_labels.begin());
  if (c >= model_.class_labels.size()) return;
  if (static_cast<int>(c) == none_index_) {
    s.label = -1;
    return;
  }
  s.label = p.label;
  s.name = model_.class_names[c];
  s.score = c < p.probabilities.size() ? p.probabilities[c] : s.score;
}

std::vector<OwnedLabelledFrames> stream_training_set(
    const std::vector<const Recording*>& recordings, int none_label) {
  if (none_label < 0) throw std::invalid_argument("stream training set: none_label must be >= 0");
  std::vector<OwnedLabelledFrames> out;
  for (const Recording* r : recordings) {
    const auto rows = static_cast<std::size_t>(r->frames.rows());
    std::vector<std::size_t> lengths;
    for (const LabelledSegment& a : r->actions) {
      if (a.end >= rows || a.start > a.end)
        throw std::invalid_argument(
            fmt::format("stream training set: an action of {} lies outside it", r->id));
      lengths.push_back(a.end - a.start + 1);
      out.push_back({r->frames.middleRows(static_cast<Eigen::Index>(a.start),
                                          static_cast<Eigen::Index>(a.end - a.start + 1)),
                     a.label, r->subject});
    }
    if (lengths.empty()) continue;  // no action: nothing says how long a piece should be
    std::sort(lengths.begin(), lengths.end());
    const std::size_t piece = std::max<std::size_t>(2, lengths[lengths.size() / 2]);
    std::vector<bool> covered(rows, false);
    for (const LabelledSegment& a : r->actions)
      std::fill(covered.begin() + static_cast<long>(a.start),
                covered.begin() + static_cast<long>(a.end) + 1, true);
    for (std::size_t t = 0; t < rows;) {
      if (covered[t]) {
        ++t;
        continue;
      }
      std::size_t end = t;
      while (end < rows && !covered[end]) ++end;
      for (std::size_t b = t; b < end; b += piece) {
        const std::size_t e = std::min(end, b + piece);
        if (e - b >= std::max<std::size_t>(2, (piece + 1) / 2))
          out.push_back(
              {r->frames.middleRows(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(e - b)),
               none_label, r->subject});
      }
      t = end;
    }
  }
  return out;
}

Recording concatenate_sequences(const std::vector<const Sequence*>& sequences, std::string id) {
  if (sequences.empty()) throw std::invalid_argument("concatenate: no sequences");
  Recording r;
  r.id = std::move(id);
  r.subject = sequences.front()->subject;
  Eigen::Index rows = 0;
  for (const Sequence* s : sequences) {
    if (s->frames.cols() != sequences.front()->frames.cols())
      throw std::invalid_argument("concatenate: sequences of different column counts");
    rows += s->frames.rows();
  }
  r.frames.resize(rows, sequences.front()->frames.cols());
  Eigen::Index at = 0;
  for (const Sequence* s : sequences) {
    if (s->frames.rows() == 0) continue;
    r.frames.middleRows(at, s->frames.rows()) = s->frames;
    r.actions.push_back({static_cast<std::size_t>(at),
                         static_cast<std::size_t>(at + s->frames.rows() - 1), s->label});
    for (Eigen::Index i = 0; i < s->frames.rows(); ++i)
      r.source_frames.push_back(static_cast<int>(at + i));
    at += s->frames.rows();
  }
  r.source = "synthetic: " + r.id;
  return r;
}

}  // namespace hgg
