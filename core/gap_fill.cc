// SPDX-License-Identifier: Apache-2.0
// Gap filling: the seed's rigid-neighbour method, splines, pattern fill and the skeleton hook,
// chosen per gap, with the table of what was done to every gap.
#include "core/gap_fill.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <utility>

#include <Eigen/Geometry>
#include <unsupported/Eigen/Splines>

namespace mocap {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Vector3d Position(const MarkerTake& take, int64_t row, int point) {
  return take.at(row, point).position_mm.cast<double>();
}

bool Valid(const MarkerTake& take, int64_t row, int point) { return take.at(row, point).valid(); }

// True when `point` is valid at every row of [first, last].
bool ValidThrough(const MarkerTake& take, int point, int64_t first, int64_t last) {
  for (int64_t r = first; r <= last; ++r) {
    if (!Valid(take, r, point)) return false;
  }
  return true;
}

std::string FrameText(const MarkerTake& take, int64_t row) {
  return std::to_string(take.first_frame + row);
}

// Mean and standard deviation of a running series (Welford: one pass, no cancellation).
class RunningStats {
 public:
  void Add(double x) {
    ++n_;
    const double delta = x - mean_;
    mean_ += delta / static_cast<double>(n_);
    m2_ += delta * (x - mean_);
  }
  int64_t count() const { return n_; }
  double mean() const { return mean_; }
  double sd() const { return n_ > 1 ? std::sqrt(m2_ / static_cast<double>(n_)) : 0.0; }

 private:
  int64_t n_ = 0;
  double mean_ = 0;
  double m2_ = 0;
};

// Smallest height of triangle abc over its longest side: 2 * area / longest^2. 0.866 for an
// equilateral triangle, 0 for collinear (or coincident) points. It bounds how much noise on
// the three markers tilts the frame they define.
double TriangleShape(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const double longest_sq =
      std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  if (!(longest_sq > 0)) return 0;
  return (b - a).cross(c - a).norm() / longest_sq;
}

// The local frame of three markers (seed-method.md, "Restoring lost markers", step 2): origin
// at a, x toward b, y from c by Gram-Schmidt, z = x cross y. (rotation, origin) is
// world_from_local.
struct LocalFrame {
  Matrix3d rotation;  // Columns: the local axes in the world.
  Vector3d origin;    // Marker a, in the world.

  Vector3d ToWorld(const Vector3d& point_in_local) const {
    return rotation * point_in_local + origin;
  }
  Vector3d ToLocal(const Vector3d& point_in_world) const {
    return rotation.transpose() * (point_in_world - origin);
  }
};

LocalFrame BuildFrame(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  LocalFrame frame;
  const Vector3d x = (b - a).normalized();
  const Vector3d v = c - a;
  const Vector3d y = (v - v.dot(x) * x).normalized();
  frame.rotation.col(0) = x;
  frame.rotation.col(1) = y;
  frame.rotation.col(2) = x.cross(y);
  frame.origin = a;
  return frame;
}

LocalFrame FrameAt(const MarkerTake& take, int64_t row, const std::array<int, 3>& triple) {
  return BuildFrame(Position(take, row, triple[0]), Position(take, row, triple[1]),
                    Position(take, row, triple[2]));
}

// What a method produced for one gap: the positions of rows pre .. post (the two bracketing
// measured rows included) before blending, or the reason it could not.
struct Attempt {
  bool ok = false;
  std::vector<Vector3d> prediction;  // Rows pre .. post.
  std::vector<std::string> neighbours;
  std::string reason;
};

Attempt Fail(std::string reason) {
  Attempt attempt;
  attempt.reason = std::move(reason);
  return attempt;
}

class GapFiller {
 public:
  GapFiller(const MarkerTake& take, const MarkerTake* static_trial, const GapFillOptions& options)
      : take_(take), static_(static_trial), options_(options) {
    if (static_ != nullptr && static_->labels == take_.labels) {
      // Same points in the same order: matched by index, which keeps repeated labels apart.
      for (int p = 0; p < take_.num_points(); ++p) static_index_.push_back(p);
    } else if (static_ != nullptr) {
      // Matched by label (the first point of a repeated label).
      std::unordered_map<std::string, int> index;
      for (int p = 0; p < static_->num_points(); ++p) index.emplace(static_->labels[p], p);
      static_index_.assign(take_.labels.size(), -1);
      for (int p = 0; p < take_.num_points(); ++p) {
        const auto it = index.find(take_.labels[p]);
        if (it != index.end()) static_index_[p] = it->second;
      }
    }
  }

  // Fills one gap into `out` and returns its table row.
  GapReport Fill(const Gap& gap, MarkerTake& out) const {
    GapReport report;
    report.gap = gap;
    report.label = take_.labels[gap.point];
    report.first_frame = take_.first_frame + gap.first_row;
    if (options_.max_gap_frames > 0 && gap.num_frames > options_.max_gap_frames) {
      report.reason = "gap longer than max_gap_frames (" + std::to_string(gap.num_frames) + " > " +
                      std::to_string(options_.max_gap_frames) + ")";
      return report;
    }

    std::vector<GapFillMethod> order;
    if (options_.method == GapFillMethod::kAuto) {
      // Auto: a short gap is best bridged by the marker's own motion; longer ones need other
      // markers, and rigid neighbours carry rotation where a single donor only carries
      // translation.
      if (gap.num_frames <= options_.spline_max_gap_frames) order.push_back(GapFillMethod::kSpline);
      order.push_back(GapFillMethod::kRigid);
      if (options_.skeleton != nullptr) order.push_back(GapFillMethod::kSkeleton);
      order.push_back(GapFillMethod::kPattern);
    } else {
      order.push_back(options_.method);
    }

    for (const GapFillMethod method : order) {
      Attempt attempt = Try(method, gap);
      if (!attempt.ok) {
        if (!report.reason.empty()) report.reason += "; ";
        report.reason += std::string(GapFillMethodName(method)) + ": " + attempt.reason;
        continue;
      }
      Write(gap, attempt, out, report);
      report.method = method;
      report.neighbours = std::move(attempt.neighbours);
      report.reason.clear();
      return report;
    }
    return report;
  }

 private:
  Attempt Try(GapFillMethod method, const Gap& gap) const {
    switch (method) {
      case GapFillMethod::kRigid:
        return Rigid(gap);
      case GapFillMethod::kSpline:
        return Spline(gap);
      case GapFillMethod::kPattern:
        return Pattern(gap);
      case GapFillMethod::kSkeleton:
        return Skeleton(gap);
      case GapFillMethod::kNone:
      case GapFillMethod::kAuto:
        break;
    }
    return Fail("not a fill method");
  }

  // Writes the gap's rows. Where the prediction does not pass through the measured samples
  // at the two bracketing rows, the difference at each end is interpolated linearly across
  // the gap and added, so the filled curve joins the measured one without a step (the
  // interpolation between frames of seed-method.md step 4).
  void Write(const Gap& gap, const Attempt& attempt, MarkerTake& out, GapReport& report) const {
    const int64_t pre = gap.first_row - 1;
    const int64_t post = gap.last_row() + 1;
    const Vector3d offset_pre = Position(take_, pre, gap.point) - attempt.prediction.front();
    const Vector3d offset_post = Position(take_, post, gap.point) - attempt.prediction.back();
    report.start_offset_mm = offset_pre.norm();
    report.end_offset_mm = offset_post.norm();
    const double span = static_cast<double>(post - pre);
    for (int64_t r = gap.first_row; r <= gap.last_row(); ++r) {
      const double t = static_cast<double>(r - pre) / span;
      const Vector3d filled =
          attempt.prediction[static_cast<size_t>(r - pre)] + (1 - t) * offset_pre + t * offset_post;
      MarkerTake::Sample& sample = out.at(r, gap.point);
      sample.position_mm = filled.cast<float>();
      sample.residual_mm = 0;  // C3D: computed, not measured.
      sample.camera_mask = 0;
    }
  }

  // The window over which rigidity and correlation are judged: `frames` each side of the gap
  // (0: the whole take).
  std::pair<int64_t, int64_t> Window(const Gap& gap, int frames) const {
    if (frames <= 0) return {0, take_.num_frames - 1};
    return {std::max<int64_t>(0, gap.first_row - frames),
            std::min<int64_t>(take_.num_frames - 1, gap.last_row() + frames)};
  }

  // The seed's method (seed-method.md, "Restoring lost markers", steps 1-5). Step 1, the
  // static trial, is the caller's `static_trial`; step 5 is every Fail below: with fewer than
  // three suitable neighbours the gap stays, and the table says why.
  Attempt Rigid(const Gap& gap) const {
    const int m = gap.point;
    const int64_t pre = gap.first_row - 1;
    const int64_t post = gap.last_row() + 1;
    const auto [w0, w1] = Window(gap, options_.rigid_window_frames);

    // Step 2: markers that move with the missing one. A candidate must be valid through the
    // gap and its two bracketing rows (it carries the frame there and anchors the blend), and
    // its distance to the marker must stay constant over the frames both are seen.
    struct Candidate {
      int point;
      double distance_sd_mm;
      double mean_distance_mm;
    };
    std::vector<Candidate> candidates;
    for (int p = 0; p < take_.num_points(); ++p) {
      if (p == m || !ValidThrough(take_, p, pre, post)) continue;
      RunningStats distance;
      for (int64_t r = w0; r <= w1; ++r) {
        if (Valid(take_, r, m) && Valid(take_, r, p)) {
          distance.Add((Position(take_, r, m) - Position(take_, r, p)).norm());
        }
      }
      if (distance.count() < options_.rigid_min_common_frames ||
          distance.sd() > options_.rigid_max_distance_sd_mm ||
          distance.mean() > options_.rigid_max_neighbour_distance_mm) {
        continue;
      }
      candidates.push_back({p, distance.sd(), distance.mean()});
    }
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
      return a.distance_sd_mm < b.distance_sd_mm;
    });
    if (candidates.size() < 3) {  // Step 5.
      std::string reason = "fewer than three rigid neighbours valid through the gap (found " +
                           std::to_string(candidates.size());
      for (size_t i = 0; i < candidates.size(); ++i) {
        reason += (i == 0 ? ": " : ", ") + take_.labels[candidates[i].point];
      }
      return Fail(reason + ")");
    }
    if (candidates.size() > static_cast<size_t>(options_.rigid_max_candidates)) {
      candidates.resize(static_cast<size_t>(options_.rigid_max_candidates));
    }

    // The neighbours must also be rigid with each other: distances between candidates i and j
    // over the window frames where the marker is seen too.
    const size_t k = candidates.size();
    Eigen::MatrixXd pair_sd =
        Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k));
    for (size_t i = 0; i < k; ++i) {
      for (size_t j = i + 1; j < k; ++j) {
        RunningStats distance;
        const int pi = candidates[i].point;
        const int pj = candidates[j].point;
        for (int64_t r = w0; r <= w1; ++r) {
          if (Valid(take_, r, m) && Valid(take_, r, pi) && Valid(take_, r, pj)) {
            distance.Add((Position(take_, r, pi) - Position(take_, r, pj)).norm());
          }
        }
        const double sd = distance.count() >= options_.rigid_min_common_frames
                              ? distance.sd()
                              : std::numeric_limits<double>::infinity();
        pair_sd(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = sd;
        pair_sd(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = sd;
      }
    }

    // Rank the triples by how well their frame carries the marker over the window: the RMS
    // spread of the marker's coordinates in the triple's frame (mm), i.e. the error of
    // predicting it from the triple with constant local coordinates. That is what the distance
    // SDs approximate, with rotation about the neighbours included, and it grows with the
    // lever arm, so near, well-spread neighbours win.
    struct Triple {
      std::array<int, 3> points;
      double cost;
    };
    std::vector<Triple> triples;
    bool any_rigid_triple = false;
    for (size_t i = 0; i < k; ++i) {
      for (size_t j = i + 1; j < k; ++j) {
        for (size_t l = j + 1; l < k; ++l) {
          const std::array<size_t, 3> idx = {i, j, l};
          bool rigid = true;
          for (size_t a = 0; a < 3; ++a) {
            const double sd = pair_sd(static_cast<Eigen::Index>(idx[a]),
                                      static_cast<Eigen::Index>(idx[(a + 1) % 3]));
            if (!(sd <= options_.rigid_max_distance_sd_mm)) rigid = false;
          }
          if (!rigid) continue;
          any_rigid_triple = true;
          // Well conditioned in every frame the frame is rebuilt (the gap and its ends).
          std::array<int, 3> points = {candidates[i].point, candidates[j].point,
                                       candidates[l].point};
          double min_shape = std::numeric_limits<double>::infinity();
          for (int64_t r = pre; r <= post; ++r) {
            min_shape = std::min(min_shape, TriangleShape(Position(take_, r, points[0]),
                                                          Position(take_, r, points[1]),
                                                          Position(take_, r, points[2])));
          }
          if (min_shape < options_.rigid_min_triangle_shape) continue;
          // Origin at the nearest neighbour, x toward the next nearest (step 2).
          std::sort(points.begin(), points.end(), [&](int p, int q) {
            return (Position(take_, pre, p) - Position(take_, pre, m)).squaredNorm() <
                   (Position(take_, pre, q) - Position(take_, pre, m)).squaredNorm();
          });
          const double cost = LocalSpreadMm(m, points, w0, w1);
          if (!std::isfinite(cost)) continue;
          triples.push_back({points, cost});
        }
      }
    }
    if (triples.empty()) {
      std::string names;
      for (const Candidate& c : candidates)
        names += (names.empty() ? "" : ", ") + take_.labels[c.point];
      return Fail(std::string(any_rigid_triple
                                  ? "the rigid neighbours are collinear (no well-conditioned "
                                    "frame of three)"
                                  : "no three rigid neighbours are rigid with each other") +
                  " (candidates: " + names + ")");
    }
    std::sort(triples.begin(), triples.end(),
              [](const Triple& a, const Triple& b) { return a.cost < b.cost; });

    // Step 3: the marker's coordinates in the triple's frame; the best triple whose reference
    // can be computed wins. With the static trial as the reference, a triple that is rigid in
    // this take may still span a joint the static trial holds differently (an elbow kept still
    // through a walk): its static coordinates then miss the marker at the gap's ends by
    // centimetres, and the blend repairs only the ends. So among the best few triples the one
    // whose prediction meets the measured marker at both ends wins (the adjacent-frames reference
    // meets them by construction). Four: on the simulated takes of bench/gap_fill_study (seeds
    // 1-4) two, three, four and six candidates gave the lowest error at four; trying every triple
    // was worse (1.07-1.89 mm against 0.82-0.94 mm), as ill-conditioned triples then win by
    // meeting the ends by chance.
    constexpr size_t kStaticTriplesTried = 4;
    std::string first_failure;
    Attempt best;
    double best_offset_mm = std::numeric_limits<double>::infinity();
    size_t tried = 0;
    const int64_t pre_row = gap.first_row - 1;
    const int64_t post_row = gap.last_row() + 1;
    for (const Triple& triple : triples) {
      std::string failure;
      Attempt attempt = RigidWith(gap, triple.points, &failure);
      if (!attempt.ok) {
        if (first_failure.empty()) first_failure = failure;
        continue;
      }
      if (options_.rigid_reference != RigidReference::kStaticTrial) return attempt;
      const double offset_mm = (Position(take_, pre_row, m) - attempt.prediction.front()).norm() +
                               (Position(take_, post_row, m) - attempt.prediction.back()).norm();
      if (offset_mm < best_offset_mm) {
        best_offset_mm = offset_mm;
        best = std::move(attempt);
      }
      if (++tried == kStaticTriplesTried) break;
    }
    if (best.ok) return best;
    return Fail(first_failure);
  }

  // RMS distance of the marker's local coordinates in the frame of `triple` from their mean,
  // over the rows of [w0, w1] where all four are valid and the frame is well conditioned;
  // infinity when fewer than rigid_min_common_frames such rows exist.
  double LocalSpreadMm(int m, const std::array<int, 3>& triple, int64_t w0, int64_t w1) const {
    auto usable = [&](int64_t r) {
      if (!Valid(take_, r, m) || !Valid(take_, r, triple[0]) || !Valid(take_, r, triple[1]) ||
          !Valid(take_, r, triple[2])) {
        return false;
      }
      return TriangleShape(Position(take_, r, triple[0]), Position(take_, r, triple[1]),
                           Position(take_, r, triple[2])) >= options_.rigid_min_triangle_shape;
    };
    Vector3d sum = Vector3d::Zero();
    int64_t count = 0;
    for (int64_t r = w0; r <= w1; ++r) {
      if (!usable(r)) continue;
      sum += FrameAt(take_, r, triple).ToLocal(Position(take_, r, m));
      ++count;
    }
    if (count < options_.rigid_min_common_frames) return std::numeric_limits<double>::infinity();
    const Vector3d mean = sum / static_cast<double>(count);
    double sum_sq = 0;
    for (int64_t r = w0; r <= w1; ++r) {
      if (!usable(r)) continue;
      sum_sq += (FrameAt(take_, r, triple).ToLocal(Position(take_, r, m)) - mean).squaredNorm();
    }
    return std::sqrt(sum_sq / static_cast<double>(count));
  }

  // Steps 3-4 for one triple: local coordinates from the reference (step 3: the static trial,
  // or the adjacent frames), mapped back to the world frame by frame (step 4; the
  // interpolation between frames is the blend in Write).
  Attempt RigidWith(const Gap& gap, const std::array<int, 3>& triple, std::string* failure) const {
    const int m = gap.point;
    const int64_t pre = gap.first_row - 1;
    const int64_t post = gap.last_row() + 1;
    Vector3d local_before = Vector3d::Zero();
    Vector3d local_after = Vector3d::Zero();
    if (options_.rigid_reference == RigidReference::kStaticTrial) {
      if (static_ == nullptr) {
        *failure = "no static trial given (rigid_reference is the static trial)";
        return {};
      }
      std::array<int, 4> s{};
      const std::array<int, 4> points = {triple[0], triple[1], triple[2], m};
      for (size_t i = 0; i < 4; ++i) {
        s[i] = static_index_[static_cast<size_t>(points[i])];
        if (s[i] < 0) {
          *failure = "static trial has no marker '" + take_.labels[points[i]] + "'";
          return {};
        }
      }
      // Averaging the local coordinates (not the positions) keeps the reference right even if
      // the performer sways during the static trial.
      Vector3d sum = Vector3d::Zero();
      int64_t count = 0;
      for (int64_t r = 0; r < static_->num_frames; ++r) {
        bool all = true;
        for (const int p : s) all = all && Valid(*static_, r, p);
        if (!all) continue;
        const Vector3d a = Position(*static_, r, s[0]);
        const Vector3d b = Position(*static_, r, s[1]);
        const Vector3d c = Position(*static_, r, s[2]);
        if (TriangleShape(a, b, c) < options_.rigid_min_triangle_shape) continue;
        sum += BuildFrame(a, b, c).ToLocal(Position(*static_, r, s[3]));
        ++count;
      }
      if (count == 0) {
        *failure = "static trial has no well-conditioned frame where " + take_.labels[m] + ", " +
                   take_.labels[triple[0]] + ", " + take_.labels[triple[1]] + " and " +
                   take_.labels[triple[2]] + " are all valid";
        return {};
      }
      local_before = local_after = sum / static_cast<double>(count);
    } else {
      // The take's own frames on each side: rows pre, pre - 1, ... (and post, post + 1, ...)
      // while all four are valid, up to rigid_context_frames; pre and post always qualify.
      auto average = [&](int64_t start, int64_t step) {
        Vector3d sum = Vector3d::Zero();
        int count = 0;
        for (int64_t r = start;
             r >= 0 && r < take_.num_frames && count < options_.rigid_context_frames; r += step) {
          if (!Valid(take_, r, m) || !Valid(take_, r, triple[0]) || !Valid(take_, r, triple[1]) ||
              !Valid(take_, r, triple[2])) {
            break;
          }
          sum += FrameAt(take_, r, triple).ToLocal(Position(take_, r, m));
          ++count;
        }
        return Vector3d(sum / static_cast<double>(std::max(count, 1)));
      };
      local_before = average(pre, -1);
      local_after = average(post, +1);
    }

    Attempt attempt;
    attempt.ok = true;
    attempt.prediction.reserve(static_cast<size_t>(post - pre + 1));
    const double span = static_cast<double>(post - pre);
    for (int64_t r = pre; r <= post; ++r) {
      const double t = static_cast<double>(r - pre) / span;
      const Vector3d local = (1 - t) * local_before + t * local_after;
      attempt.prediction.push_back(FrameAt(take_, r, triple).ToWorld(local));
    }
    for (const int p : triple) attempt.neighbours.push_back(take_.labels[p]);
    return attempt;
  }

  // Spline fill from the valid samples just before and after the gap (up to
  // spline_context_frames on each side, contiguous with the gap).
  Attempt Spline(const Gap& gap) const {
    if (gap.num_frames > options_.spline_max_gap_frames) {
      return Fail("gap longer than spline_max_gap_frames (" + std::to_string(gap.num_frames) +
                  " > " + std::to_string(options_.spline_max_gap_frames) + ")");
    }
    const int m = gap.point;
    const int64_t pre = gap.first_row - 1;
    const int64_t post = gap.last_row() + 1;
    std::vector<int64_t> rows;
    for (int64_t r = pre; r >= 0 && Valid(take_, r, m) && pre - r < options_.spline_context_frames;
         --r) {
      rows.push_back(r);
    }
    std::reverse(rows.begin(), rows.end());
    const size_t before = rows.size();
    for (int64_t r = post;
         r < take_.num_frames && Valid(take_, r, m) && r - post < options_.spline_context_frames;
         ++r) {
      rows.push_back(r);
    }
    const size_t after = rows.size() - before;
    if (before < 2 || after < 2) {
      return Fail("fewer than two valid samples on each side of the gap (" +
                  std::to_string(before) + " before, " + std::to_string(after) + " after)");
    }
    const auto n = static_cast<Eigen::Index>(rows.size());
    Attempt attempt;
    attempt.ok = true;
    if (options_.spline_fit == SplineFit::kInterpolatingCubic) {
      // Cubic B-spline through every context sample (Eigen's SplineFitting; knots by averaging
      // the frame-time parameters: Piegl & Tiller, The NURBS Book, 9.2.1).
      using Spline3d = Eigen::Spline<double, 3>;
      const double t0 = static_cast<double>(rows.front());
      const double t_span = static_cast<double>(rows.back() - rows.front());
      Eigen::Matrix<double, 3, Eigen::Dynamic> points(3, n);
      Spline3d::KnotVectorType parameters(n);
      for (Eigen::Index i = 0; i < n; ++i) {
        points.col(i) = Position(take_, rows[static_cast<size_t>(i)], m);
        parameters(i) = (static_cast<double>(rows[static_cast<size_t>(i)]) - t0) / t_span;
      }
      // GCC 12 reports a "potential null pointer dereference" inside Eigen's inlined solver
      // (its dynamic allocation, which throws rather than returning null).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
      const Spline3d spline = Eigen::SplineFitting<Spline3d>::Interpolate(points, 3, parameters);
#pragma GCC diagnostic pop
      for (int64_t r = pre; r <= post; ++r) {
        attempt.prediction.push_back(spline((static_cast<double>(r) - t0) / t_span));
      }
      return attempt;  // The blend corrects only rounding: the spline passes through pre, post.
    }
    // Smoothing quintic: one quintic piece fitted by least squares to the context samples, as
    // the limit of Woltring's quintic smoothing spline (Woltring 1986, Adv. Eng. Software 8(2))
    // over so short a span. Measurement noise is averaged rather than amplified into the gap as
    // an interpolating spline does (4x lower error at 0.05 mm noise in the tests); the blend
    // then makes it pass through the two bracketing samples.
    constexpr int kDegree = 5;
    if (n < kDegree + 1) {
      return Fail("fewer than " + std::to_string(kDegree + 1) +
                  " valid samples around the gap for the quintic (" + std::to_string(n) + ")");
    }
    const double centre = 0.5 * static_cast<double>(rows.front() + rows.back());
    const double half_span = 0.5 * static_cast<double>(rows.back() - rows.front());
    auto basis = [&](int64_t row) {
      Eigen::Matrix<double, 1, kDegree + 1> powers;
      const double u = (static_cast<double>(row) - centre) / half_span;  // In [-1, 1].
      powers(0) = 1;
      for (int d = 1; d <= kDegree; ++d) powers(d) = powers(d - 1) * u;
      return powers;
    };
    Eigen::Matrix<double, Eigen::Dynamic, kDegree + 1> design(n, kDegree + 1);
    Eigen::Matrix<double, Eigen::Dynamic, 3> samples(n, 3);
    for (Eigen::Index i = 0; i < n; ++i) {
      design.row(i) = basis(rows[static_cast<size_t>(i)]);
      samples.row(i) = Position(take_, rows[static_cast<size_t>(i)], m).transpose();
    }
    const Eigen::Matrix<double, kDegree + 1, 3> coefficients =
        design.colPivHouseholderQr().solve(samples);
    for (int64_t r = pre; r <= post; ++r) {
      attempt.prediction.push_back((basis(r) * coefficients).transpose());
    }
    return attempt;
  }

  // Pattern fill: the donor whose offset to the marker varies least around the gap carries the
  // marker through it (the marker = donor + its offset, the offset interpolated between the
  // two ends).
  Attempt Pattern(const Gap& gap) const {
    const int m = gap.point;
    const int64_t pre = gap.first_row - 1;
    const int64_t post = gap.last_row() + 1;
    const auto [w0, w1] = Window(gap, std::max(options_.pattern_window_frames, 1));
    int best = -1;
    double best_rms = std::numeric_limits<double>::infinity();
    Vector3d best_mean = Vector3d::Zero();
    for (int p = 0; p < take_.num_points(); ++p) {
      if (p == m || !ValidThrough(take_, p, pre, post)) continue;
      Vector3d sum = Vector3d::Zero();
      int before = 0;
      int after = 0;
      for (int64_t r = w0; r <= w1; ++r) {
        if (!Valid(take_, r, m) || !Valid(take_, r, p)) continue;
        sum += Position(take_, r, m) - Position(take_, r, p);
        (r < gap.first_row ? before : after) += 1;
      }
      if (before < options_.pattern_min_common_frames ||
          after < options_.pattern_min_common_frames) {
        continue;
      }
      const Vector3d mean = sum / static_cast<double>(before + after);
      double sum_sq = 0;
      for (int64_t r = w0; r <= w1; ++r) {
        if (!Valid(take_, r, m) || !Valid(take_, r, p)) continue;
        sum_sq += (Position(take_, r, m) - Position(take_, r, p) - mean).squaredNorm();
      }
      const double rms = std::sqrt(sum_sq / static_cast<double>(before + after));
      if (rms < best_rms) {
        best_rms = rms;
        best = p;
        best_mean = mean;
      }
    }
    if (best < 0) return Fail("no marker valid through the gap and seen with it on both sides");
    if (best_rms > options_.pattern_max_offset_rms_mm) {
      std::ostringstream reason;
      reason << std::fixed << std::setprecision(1) << "no marker moves with it (best, "
             << take_.labels[best] << ", has offset RMS " << best_rms
             << " mm > pattern_max_offset_rms_mm)";
      return Fail(reason.str());
    }
    Attempt attempt;
    attempt.ok = true;
    for (int64_t r = pre; r <= post; ++r) {
      attempt.prediction.push_back(Position(take_, r, best) + best_mean);
    }
    attempt.neighbours.push_back(take_.labels[best]);
    return attempt;
  }

  Attempt Skeleton(const Gap& gap) const {
    if (options_.skeleton == nullptr) return Fail("needs a solved skeleton (none given)");
    Attempt attempt;
    for (int64_t r = gap.first_row - 1; r <= gap.last_row() + 1; ++r) {
      const std::optional<Vector3d> p = options_.skeleton->PredictMarker(gap.point, r);
      if (!p || !p->allFinite()) {
        return Fail("the skeleton does not predict the marker in frame " + FrameText(take_, r));
      }
      attempt.prediction.push_back(*p);
    }
    attempt.ok = true;
    return attempt;
  }

  const MarkerTake& take_;
  const MarkerTake* static_;
  const GapFillOptions& options_;
  std::vector<int> static_index_;  // Take point -> static trial point, -1 when absent.
};

}  // namespace

std::vector<Gap> FindGaps(const MarkerTake& take) {
  std::vector<Gap> gaps;
  for (int p = 0; p < take.num_points(); ++p) {
    int64_t last_valid = -1;
    for (int64_t r = 0; r < take.num_frames; ++r) {
      if (!Valid(take, r, p)) continue;
      if (last_valid >= 0 && r - last_valid > 1) {
        gaps.push_back({p, last_valid + 1, r - last_valid - 1});
      }
      last_valid = r;
    }
  }
  return gaps;
}

std::string_view GapFillMethodName(GapFillMethod method) {
  switch (method) {
    case GapFillMethod::kNone:
      return "none";
    case GapFillMethod::kAuto:
      return "auto";
    case GapFillMethod::kRigid:
      return "rigid";
    case GapFillMethod::kSpline:
      return "spline";
    case GapFillMethod::kPattern:
      return "pattern";
    case GapFillMethod::kSkeleton:
      return "skeleton";
  }
  return "unknown";
}

StatusOr<GapFillMethod> ParseGapFillMethod(std::string_view name) {
  for (const GapFillMethod method :
       {GapFillMethod::kAuto, GapFillMethod::kRigid, GapFillMethod::kSpline,
        GapFillMethod::kPattern, GapFillMethod::kSkeleton}) {
    if (name == GapFillMethodName(method)) return method;
  }
  return Status::Error("unknown gap fill method '" + std::string(name) +
                       "' (expected auto, rigid, spline, pattern or skeleton)");
}

Status GapFillOptions::Check() const {
  auto error = [](const std::string& field, const std::string& rule) {
    return Status::Error("GapFillOptions: " + field + " " + rule);
  };
  if (method == GapFillMethod::kNone) {
    return error("method", "must be auto, rigid, spline, pattern or skeleton, not none");
  }
  if (max_gap_frames < 0) return error("max_gap_frames", "must be >= 0 (0: no limit)");
  if (spline_max_gap_frames < 1) return error("spline_max_gap_frames", "must be >= 1");
  if (spline_context_frames < 3) {
    return error("spline_context_frames", "must be >= 3 (the quintic needs 6 samples)");
  }
  if (rigid_window_frames < 0) return error("rigid_window_frames", "must be >= 0 (0: whole take)");
  if (!std::isfinite(rigid_max_distance_sd_mm) || !(rigid_max_distance_sd_mm > 0)) {
    return error("rigid_max_distance_sd_mm", "must be a positive finite number");
  }
  if (!(rigid_max_neighbour_distance_mm > 0)) {
    return error("rigid_max_neighbour_distance_mm", "must be positive");
  }
  if (rigid_min_common_frames < 2) return error("rigid_min_common_frames", "must be >= 2");
  if (!(rigid_min_triangle_shape > 0) || !(rigid_min_triangle_shape < 0.866)) {
    return error("rigid_min_triangle_shape",
                 "must be in (0, 0.866) (0.866 is an equilateral triangle)");
  }
  if (rigid_max_candidates < 3) return error("rigid_max_candidates", "must be >= 3");
  if (rigid_context_frames < 1) return error("rigid_context_frames", "must be >= 1");
  if (pattern_window_frames < 1) return error("pattern_window_frames", "must be >= 1");
  if (!std::isfinite(pattern_max_offset_rms_mm) || !(pattern_max_offset_rms_mm > 0)) {
    return error("pattern_max_offset_rms_mm", "must be a positive finite number");
  }
  if (pattern_min_common_frames < 1) return error("pattern_min_common_frames", "must be >= 1");
  return Status::Ok();
}

StatusOr<GapFillResult> FillGaps(const MarkerTake& take, const MarkerTake* static_trial,
                                 const GapFillOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  if (Status s = take.Check(); !s.ok()) return Status::Error("take: " + s.message());
  if (static_trial != nullptr) {
    if (Status s = static_trial->Check(); !s.ok()) {
      return Status::Error("static trial: " + s.message());
    }
  }
  GapFillResult result;
  result.take = take;
  const GapFiller filler(take, static_trial, options);
  for (const Gap& gap : FindGaps(take)) {
    result.gaps.push_back(filler.Fill(gap, result.take));
    (result.gaps.back().filled() ? result.num_filled : result.num_unfilled) += 1;
  }
  return result;
}

std::string FormatGapTable(const GapFillResult& result) {
  size_t label_width = 6;
  for (const GapReport& g : result.gaps) label_width = std::max(label_width, g.label.size());
  std::ostringstream out;
  out << std::left << std::setw(static_cast<int>(label_width)) << "marker" << std::right
      << std::setw(8) << "frame" << std::setw(8) << "length"
      << "  " << std::left << std::setw(9) << "method"
      << "details\n";
  for (const GapReport& g : result.gaps) {
    out << std::left << std::setw(static_cast<int>(label_width)) << g.label << std::right
        << std::setw(8) << g.first_frame << std::setw(8) << g.gap.num_frames << "  " << std::left
        << std::setw(9) << GapFillMethodName(g.method);
    if (g.filled()) {
      for (size_t i = 0; i < g.neighbours.size(); ++i) {
        out << (i == 0 ? "" : ",") << g.neighbours[i];
      }
      out << (g.neighbours.empty() ? "" : "  ") << std::fixed << std::setprecision(2)
          << "end offsets " << g.start_offset_mm << " / " << g.end_offset_mm << " mm";
    } else {
      out << "unfilled: " << g.reason;
    }
    out << '\n';
  }
  out << result.num_filled << " filled, " << result.num_unfilled << " unfilled\n";
  return out.str();
}

}  // namespace mocap
