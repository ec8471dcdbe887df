// SPDX-License-Identifier: Apache-2.0
// The global least-squares skeleton fit (Ceres): per frame, the root joint and every joint
// rotation fitted to all measured markers through the rigid hierarchy's forward kinematics.
//
// This is the global optimisation of Lu and O'Connor ("Bone position estimation from skin marker
// co-ordinates using global optimisation with joint constraints", J. Biomech. 32(2), 1999), the
// inverse kinematics of OpenSim (Delp et al., IEEE TBME 54(11), 2007): ball joints at the static
// trial's joint centres, one unit quaternion per joint (Ceres' QuaternionManifold), a Huber loss
// per marker, and a weak prior towards the previous frame's rotations.
//
// The problem is built once per bound take (every marker the take has a label for, every
// rotation); per frame, missing markers' residual blocks are removed and returning ones added
// back. Ceres allocates inside Solve (its program, evaluator and linear solver are rebuilt on
// every call); that is the price of using it here, ~1.5 ms a frame on ballet72. Frames may be
// solved in any order: the prior and the start are the last solved frame's.
#include "triangulation/skeleton_fit.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <ceres/ceres.h>
#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/manifold.h>
#include <ceres/rotation.h>

namespace mocap {
namespace {

// Derivatives per Jet pass of the dynamic autodiff: a chain of d segments has 3 + 4 d
// parameters (43 for a hand of ballet72), so a stride of 4 costs the same flops as any other
// (ceil(n / s) passes of s + 1 lanes) while each pass stays small enough to live in registers.
constexpr int kJetStride = 4;

// Where the markers are in the current frame; the cost functions read it (one per model marker).
struct MarkerState {
  double measured_mm[3] = {0, 0, 0};
  double weight = 0;  // The option weight while measured; 0 while missing (weight mode only).
};

// weight * (predicted - measured) for one marker, predicted through the FK chain root -> ... ->
// the marker's segment, as SkeletonModel::Forward composes it:
//   joint(c) = joint(parent) + R_world(parent) * offset_from_parent_joint(c),
//   R_world(c) = R_world(parent) * parent_from_segment(c),
//   marker = joint(s) + R_world(s) * (position_in_segment - joint_in_segment(s)).
// Parameters: the root joint (3), then one unit quaternion (w, x, y, z) per chain segment.
struct MarkerResidual {
  std::vector<Eigen::Vector3d> offsets_mm;  // [i] for chain segment i >= 1, parent's axes.
  Eigen::Vector3d marker_from_joint_mm = Eigen::Vector3d::Zero();  // The segment's axes.
  const MarkerState* state = nullptr;

  template <typename T>
  bool operator()(T const* const* parameters, T* residual) const {
    T joint[3] = {parameters[0][0], parameters[0][1], parameters[0][2]};
    T rotation[4] = {parameters[1][0], parameters[1][1], parameters[1][2], parameters[1][3]};
    for (size_t i = 1; i < offsets_mm.size(); ++i) {
      const T offset[3] = {T(offsets_mm[i].x()), T(offsets_mm[i].y()), T(offsets_mm[i].z())};
      T step[3];
      ceres::UnitQuaternionRotatePoint(rotation, offset, step);
      for (int k = 0; k < 3; ++k) joint[k] += step[k];
      T composed[4];
      ceres::QuaternionProduct(rotation, parameters[1 + i], composed);
      for (int k = 0; k < 4; ++k) rotation[k] = composed[k];
    }
    const T local[3] = {T(marker_from_joint_mm.x()), T(marker_from_joint_mm.y()),
                        T(marker_from_joint_mm.z())};
    T arm[3];
    ceres::UnitQuaternionRotatePoint(rotation, local, arm);
    for (int k = 0; k < 3; ++k) {
      residual[k] = state->weight * (joint[k] + arm[k] - state->measured_mm[k]);
    }
    return true;
  }
};

// weight * log(previous^-1 * q): the rotation from the previous frame's joint rotation, as a
// rotation vector (rad), so an unconstrained rotation stays where it was.
struct RotationPrior {
  const double* previous = nullptr;  // w, x, y, z; the Impl's array, updated every frame.
  double weight = 0;

  template <typename T>
  bool operator()(const T* q, T* residual) const {
    const T inverse[4] = {T(previous[0]), T(-previous[1]), T(-previous[2]), T(-previous[3])};
    T delta[4];
    ceres::QuaternionProduct(inverse, q, delta);
    T rotation_vector[3];
    ceres::QuaternionToAngleAxis(delta, rotation_vector);
    for (int k = 0; k < 3; ++k) residual[k] = weight * rotation_vector[k];
    return true;
  }
};

void StoreQuaternion(const Eigen::Quaterniond& q, double* out) {
  const Eigen::Quaterniond n = q.normalized();
  out[0] = n.w();
  out[1] = n.x();
  out[2] = n.y();
  out[3] = n.z();
}

Eigen::Quaterniond LoadQuaternion(const double* in) {
  return Eigen::Quaterniond(in[0], in[1], in[2], in[3]).normalized();
}

std::string FiniteNonNegative(const char* field, double value) {
  if (std::isfinite(value) && value >= 0) return {};
  return std::string("SkeletonFitOptions: ") + field + " must be a finite number >= 0, got " +
         std::to_string(value);
}

}  // namespace

Status SkeletonFitOptions::Check() const {
  for (const auto& [field, value] :
       {std::pair<const char*, double>{"huber_mm", huber_mm},
        std::pair<const char*, double>{"smoothness_mm_per_rad", smoothness_mm_per_rad}}) {
    std::string error = FiniteNonNegative(field, value);
    if (!error.empty()) return Status::Error(std::move(error));
  }
  if (max_iterations < 1) {
    return Status::Error("SkeletonFitOptions: max_iterations must be at least 1, got " +
                         std::to_string(max_iterations));
  }
  if (min_markers < 1) {
    return Status::Error("SkeletonFitOptions: min_markers must be at least 1, got " +
                         std::to_string(min_markers));
  }
  for (size_t i = 0; i < marker_weights.size(); ++i) {
    const auto& [name, weight] = marker_weights[i];
    if (name.empty()) {
      return Status::Error("SkeletonFitOptions: marker_weights[" + std::to_string(i) +
                           "] has an empty marker name");
    }
    if (!std::isfinite(weight) || weight < 0) {
      return Status::Error("SkeletonFitOptions: marker_weights['" + name +
                           "'] must be a finite number >= 0, got " + std::to_string(weight));
    }
    for (size_t j = 0; j < i; ++j) {
      if (marker_weights[j].first == name) {
        return Status::Error("SkeletonFitOptions: marker_weights names '" + name + "' twice");
      }
    }
  }
  return Status::Ok();
}

struct OptimizingSkeletonSolver::Impl {
  explicit Impl(SkeletonModel m) : model(std::move(m)) {}

  void BuildProblem();
  // The start and the prior's reference on a frame with no previous solution: the static
  // rotations, the root where the static pose's centroid of the measured markers moves onto
  // theirs.
  void StartFromStatic();
  void StartFromSeed(const MarkerTake& take, int64_t frame);
  void MarkAllInvalid(const std::string& message, SkeletonPose* pose) const;

  SkeletonModel model;
  SkeletonFitOptions options;
  std::unique_ptr<SeedSkeletonSolver> seed;
  SkeletonPose seed_pose;

  int root = 0;
  std::vector<std::vector<int>> chain_of_segment;  // Root first, the segment last.
  std::vector<double> weight_of_marker;            // Options' weights by model marker.
  std::vector<Eigen::Vector3d> static_marker_mm;   // Markers in the static pose, world.
  Eigen::Vector3d static_root_mm = Eigen::Vector3d::Zero();

  // The parameters Ceres changes in place, and the previous frame's solution (the prior's
  // reference and the start of the next frame).
  double root_mm[3] = {0, 0, 0};
  std::vector<double> rotations;  // 4 per segment, w x y z.
  double previous_root_mm[3] = {0, 0, 0};
  std::vector<double> previous_rotations;
  bool have_previous = false;

  // Per model marker: where it is in this frame, whether it is measured, its point in the take.
  std::vector<MarkerState> marker_state;
  std::vector<uint8_t> measured;
  std::vector<int> point_of_marker;
  std::vector<uint8_t> subtree_measured;  // Per segment.
  std::vector<Eigen::Quaterniond> rotation_scratch;

  const MarkerTake* bound_take = nullptr;
  size_t bound_labels = 0;

  // Cost functions are owned here (not by the problem) so a missing marker's block can be
  // taken out of the problem and put back when the marker returns.
  std::vector<std::unique_ptr<ceres::CostFunction>> marker_costs;  // Per model marker.
  std::vector<std::vector<double*>> marker_parameters;             // Root joint, chain.
  std::vector<ceres::ResidualBlockId> marker_blocks;               // nullptr: not in problem.
  std::vector<std::unique_ptr<ceres::CostFunction>> prior_costs;
  std::unique_ptr<ceres::LossFunction> loss;
  ceres::QuaternionManifold quaternion_manifold;
  std::unique_ptr<ceres::Problem> problem;  // Declared after what it borrows: destroyed first.
  ceres::Solver::Options solver_options;
  double last_cost = 0;
  int last_iterations = 0;
};

void OptimizingSkeletonSolver::Impl::BuildProblem() {
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  // Markers come and go frame by frame: their blocks are removed and added back.
  problem_options.enable_fast_removal = true;
  problem = std::make_unique<ceres::Problem>(problem_options);
  std::fill(marker_blocks.begin(), marker_blocks.end(), nullptr);
  const int num_segments = model.num_segments();
  problem->AddParameterBlock(root_mm, 3);
  for (int s = 0; s < num_segments; ++s) {
    double* q = &rotations[4 * static_cast<size_t>(s)];
    problem->AddParameterBlock(q, 4, &quaternion_manifold);
    if (model.segment(s).rotation_fixed) {
      problem->SetParameterBlockConstant(q);
    } else if (options.smoothness_mm_per_rad > 0) {
      problem->AddResidualBlock(prior_costs[static_cast<size_t>(s)].get(), nullptr, q);
    }
  }
}

void OptimizingSkeletonSolver::Impl::StartFromStatic() {
  Eigen::Vector3d sum_measured = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_static = Eigen::Vector3d::Zero();
  int count = 0;
  for (size_t m = 0; m < measured.size(); ++m) {
    if (!measured[m]) continue;
    sum_measured += Eigen::Vector3d(marker_state[m].measured_mm);
    sum_static += static_marker_mm[m];
    ++count;
  }
  Eigen::Vector3d root_joint = static_root_mm;
  if (count > 0) root_joint += (sum_measured - sum_static) / count;
  for (int k = 0; k < 3; ++k) root_mm[k] = root_joint[k];
  for (int s = 0; s < model.num_segments(); ++s) {
    StoreQuaternion(model.segment(s).static_parent_from_segment,
                    &rotations[4 * static_cast<size_t>(s)]);
  }
}

void OptimizingSkeletonSolver::Impl::StartFromSeed(const MarkerTake& take, int64_t frame) {
  // Pose and frame are checked by the caller, so the seed cannot fail here; segments it could
  // not solve keep the previous frame's rotation.
  if (!seed->Solve(take, frame, &seed_pose).ok()) return;
  for (int s = 0; s < model.num_segments(); ++s) {
    const SkeletonPose::Segment& seg = seed_pose.segments[static_cast<size_t>(s)];
    if (!seg.local_valid || model.segment(s).rotation_fixed) continue;
    StoreQuaternion(seg.parent_from_segment, &rotations[4 * static_cast<size_t>(s)]);
    if (s == root) {
      for (int k = 0; k < 3; ++k) root_mm[k] = seg.joint_mm[k];
    }
  }
}

void OptimizingSkeletonSolver::Impl::MarkAllInvalid(const std::string& message,
                                                    SkeletonPose* pose) const {
  for (SkeletonPose::Segment& seg : pose->segments) {
    seg.valid = false;
    seg.local_valid = false;
    seg.message = message;
  }
  for (SkeletonPose::Chain& chain : pose->chains) {
    chain.valid = false;
    chain.message = message;
  }
  pose->num_valid_segments = 0;
}

OptimizingSkeletonSolver::OptimizingSkeletonSolver() = default;
OptimizingSkeletonSolver::~OptimizingSkeletonSolver() = default;

StatusOr<std::unique_ptr<OptimizingSkeletonSolver>> OptimizingSkeletonSolver::Create(
    const SkeletonTemplate& skeleton, const SubjectCalibration& calibration,
    const SkeletonFitOptions& options) {
  Status checked = options.Check();
  if (!checked.ok()) return checked;
  StatusOr<SkeletonModel> built = SkeletonModel::Create(skeleton, calibration);
  if (!built.ok()) return built.status();
  std::unique_ptr<OptimizingSkeletonSolver> solver(new OptimizingSkeletonSolver());
  solver->impl_ = std::make_unique<Impl>(std::move(built).value());
  Impl& impl = *solver->impl_;
  impl.options = options;
  const SkeletonModel& m = impl.model;
  const size_t num_segments = static_cast<size_t>(m.num_segments());
  const size_t num_markers = m.markers().size();

  impl.weight_of_marker.assign(num_markers, 1.0);
  for (const auto& [name, weight] : options.marker_weights) {
    size_t found = num_markers;
    for (size_t k = 0; k < num_markers; ++k) {
      if (m.markers()[k].name == name) found = k;
    }
    if (found == num_markers) {
      return Status::Error("optimizing skeleton solver '" + skeleton.name() +
                           "': marker_weights names '" + name +
                           "', which is not a marker of the subject calibration");
    }
    impl.weight_of_marker[found] = weight;
  }
  if (options.start_from_seed) {
    auto seed = SeedSkeletonSolver::Create(skeleton, calibration);
    if (!seed.ok()) {
      return Status::Error(
          "optimizing skeleton solver: the seed solver that gives its start "
          "(start_from_seed) cannot be built: " +
          seed.message());
    }
    impl.seed = std::move(seed).value();
    impl.seed_pose = impl.seed->MakePose();
  }

  impl.chain_of_segment.resize(num_segments);
  for (size_t s = 0; s < num_segments; ++s) {
    std::vector<int>& chain = impl.chain_of_segment[s];
    for (int up = static_cast<int>(s); up >= 0; up = m.segment(up).parent) chain.push_back(up);
    std::reverse(chain.begin(), chain.end());
    if (m.segment(static_cast<int>(s)).parent < 0) impl.root = static_cast<int>(s);
  }

  // The static pose: the calibration's root joint and the static joint rotations.
  const SubjectCalibration::Segment& root_cal =
      calibration.segments[static_cast<size_t>(impl.root)];
  impl.static_root_mm = root_cal.world_from_segment * root_cal.joint_in_segment_mm;
  impl.rotation_scratch.resize(num_segments);
  for (size_t s = 0; s < num_segments; ++s) {
    impl.rotation_scratch[s] = m.segment(static_cast<int>(s)).static_parent_from_segment;
  }
  SkeletonPose static_pose;
  m.PoseFromRotations(impl.static_root_mm, impl.rotation_scratch, &static_pose);
  impl.static_marker_mm.resize(num_markers);
  for (size_t k = 0; k < num_markers; ++k) {
    impl.static_marker_mm[k] = *m.PredictMarker(static_cast<int>(k), static_pose);
  }

  impl.rotations.assign(4 * num_segments, 0.0);
  impl.previous_rotations.assign(4 * num_segments, 0.0);
  impl.marker_state.resize(num_markers);
  impl.measured.assign(num_markers, 0);
  impl.subtree_measured.assign(num_segments, 0);
  impl.marker_blocks.assign(num_markers, nullptr);

  for (size_t k = 0; k < num_markers; ++k) {
    const SkeletonModel::Marker& marker = m.markers()[k];
    auto* functor = new MarkerResidual();
    const std::vector<int>& chain = impl.chain_of_segment[static_cast<size_t>(marker.segment)];
    functor->offsets_mm.resize(chain.size());
    for (size_t i = 1; i < chain.size(); ++i) {
      functor->offsets_mm[i] = m.segment(chain[i]).offset_from_parent_joint_mm;
    }
    functor->marker_from_joint_mm =
        marker.position_in_segment_mm - m.segment(marker.segment).joint_in_segment_mm;
    functor->state = &impl.marker_state[k];
    auto cost =
        std::make_unique<ceres::DynamicAutoDiffCostFunction<MarkerResidual, kJetStride>>(functor);
    cost->AddParameterBlock(3);
    for (size_t i = 0; i < chain.size(); ++i) cost->AddParameterBlock(4);
    cost->SetNumResiduals(3);
    impl.marker_costs.push_back(std::move(cost));
    std::vector<double*> parameters = {impl.root_mm};
    for (int seg : chain) parameters.push_back(&impl.rotations[4 * static_cast<size_t>(seg)]);
    impl.marker_parameters.push_back(std::move(parameters));
  }
  impl.prior_costs.resize(num_segments);
  for (size_t s = 0; s < num_segments; ++s) {
    auto* functor = new RotationPrior();
    functor->previous = &impl.previous_rotations[4 * s];
    functor->weight = options.smoothness_mm_per_rad;
    impl.prior_costs[s] =
        std::make_unique<ceres::AutoDiffCostFunction<RotationPrior, 3, 4>>(functor);
  }
  if (options.huber_mm > 0) impl.loss = std::make_unique<ceres::HuberLoss>(options.huber_mm);

  ceres::Solver::Options& so = impl.solver_options;
  // ~70 parameters, dense (every marker depends on the root): the normal equations with a
  // Cholesky factorisation ran 1.7 times as fast as DENSE_QR here (ballet72, 650 against 380
  // frames/s) at the same iterations and errors.
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = options.max_iterations;
  so.num_threads = 1;
  so.minimizer_progress_to_stdout = false;
  so.logging_type = ceres::SILENT;
  return solver;
}

void OptimizingSkeletonSolver::Reset() {
  impl_->bound_take = nullptr;
  impl_->bound_labels = 0;
  impl_->have_previous = false;
  if (impl_->seed != nullptr) impl_->seed->Reset();
}

SkeletonPose OptimizingSkeletonSolver::MakePose() const {
  SkeletonPose pose;
  pose.segments.resize(static_cast<size_t>(impl_->model.num_segments()));
  pose.chains.resize(impl_->model.skeleton().ik_chains().size());
  return pose;
}

Status OptimizingSkeletonSolver::Solve(const MarkerTake& take, int64_t frame, SkeletonPose* pose) {
  if (pose == nullptr) return Status::Error("optimizing skeleton solver: pose is null");
  if (frame < 0 || frame >= take.num_frames) {
    return Status::Error("optimizing skeleton solver: row " + std::to_string(frame) +
                         " out of range [0, " + std::to_string(take.num_frames) + ")");
  }
  Impl& impl = *impl_;
  const SkeletonModel& m = impl.model;
  const size_t num_segments = static_cast<size_t>(m.num_segments());
  const size_t num_markers = m.markers().size();
  if (&take != impl.bound_take || take.labels.size() != impl.bound_labels) {
    impl.point_of_marker = m.BindLabels(take.labels);
    impl.bound_take = &take;
    impl.bound_labels = take.labels.size();
    impl.have_previous = false;  // Another take: its first frame starts afresh.
    impl.BuildProblem();
  }
  if (pose->segments.size() != num_segments ||
      pose->chains.size() != m.skeleton().ik_chains().size()) {
    *pose = MakePose();
  }
  pose->frame = frame;
  impl.last_cost = 0;
  impl.last_iterations = 0;

  // What is measured in this frame.
  int count = 0;
  std::fill(impl.subtree_measured.begin(), impl.subtree_measured.end(), 0);
  for (size_t k = 0; k < num_markers; ++k) {
    const int point = impl.point_of_marker[k];
    const double weight = impl.weight_of_marker[k];
    bool ok = point >= 0 && weight > 0;
    if (ok) {
      const MarkerTake::Sample& sample = take.at(frame, point);
      ok = sample.valid();
      if (ok) {
        for (int i = 0; i < 3; ++i) impl.marker_state[k].measured_mm[i] = sample.position_mm[i];
      }
    }
    impl.measured[k] = ok ? 1 : 0;
    impl.marker_state[k].weight = ok ? weight : 0.0;
    if (ok) {
      ++count;
      impl.subtree_measured[static_cast<size_t>(m.markers()[k].segment)] = 1;
    }
  }
  if (count < impl.options.min_markers) {
    impl.MarkAllInvalid(
        "optimizing skeleton solver: " + std::to_string(count) + " markers measured in frame " +
            std::to_string(frame + take.first_frame) + ", fewer than min_markers = " +
            std::to_string(impl.options.min_markers) + "; frame not solved",
        pose);
    return Status::Ok();
  }
  // Template order has parents first: children fold into their parents from the back.
  for (size_t s = num_segments; s-- > 0;) {
    const int parent = m.segment(static_cast<int>(s)).parent;
    if (parent >= 0 && impl.subtree_measured[s]) {
      impl.subtree_measured[static_cast<size_t>(parent)] = 1;
    }
  }

  // The start: the previous frame's solution (the static pose on a take's first frame) and,
  // where the seed solved a segment, the seed's rotation. The prior pulls towards the previous
  // frame's solution; on the first frame, towards the start.
  if (impl.have_previous) {
    std::copy(impl.previous_rotations.begin(), impl.previous_rotations.end(),
              impl.rotations.begin());
    std::copy(impl.previous_root_mm, impl.previous_root_mm + 3, impl.root_mm);
  } else {
    impl.StartFromStatic();
  }
  if (impl.seed) impl.StartFromSeed(take, frame);
  if (!impl.have_previous) {
    std::copy(impl.rotations.begin(), impl.rotations.end(), impl.previous_rotations.begin());
  }

  // Missing markers leave the problem and returning ones come back: cheaper than keeping every
  // block with a weight of 0 (measured in the report of the tests: 30 % of the samples missing,
  // ballet72 570 against 400 frames/s; no difference with every marker present).
  for (size_t k = 0; k < num_markers; ++k) {
    ceres::ResidualBlockId& block = impl.marker_blocks[k];
    if (impl.measured[k] && block == nullptr) {
      block = impl.problem->AddResidualBlock(impl.marker_costs[k].get(), impl.loss.get(),
                                             impl.marker_parameters[k]);
    } else if (!impl.measured[k] && block != nullptr) {
      impl.problem->RemoveResidualBlock(block);
      block = nullptr;
    }
  }

  ceres::Solver::Summary summary;
  ceres::Solve(impl.solver_options, impl.problem.get(), &summary);
  if (!summary.IsSolutionUsable()) {
    impl.MarkAllInvalid("optimizing skeleton solver: the fit of frame " +
                            std::to_string(frame + take.first_frame) +
                            " failed: " + summary.message,
                        pose);
    return Status::Ok();
  }
  impl.last_cost = summary.final_cost;
  impl.last_iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;

  for (size_t s = 0; s < num_segments; ++s) {
    impl.rotation_scratch[s] = LoadQuaternion(&impl.rotations[4 * s]);
  }
  const Eigen::Vector3d root_joint(impl.root_mm[0], impl.root_mm[1], impl.root_mm[2]);
  m.PoseFromRotations(root_joint, impl.rotation_scratch, pose);
  // A segment is known when a marker rides on it or below it; a fixed rotation needs none (it
  // turns with its parent, like the toes).
  for (size_t s = 0; s < num_segments; ++s) {
    const SkeletonModel::Segment& seg = m.segment(static_cast<int>(s));
    const bool parent_valid =
        seg.parent < 0 || pose->segments[static_cast<size_t>(seg.parent)].valid;
    const bool known = impl.subtree_measured[s] || (seg.rotation_fixed && seg.parent >= 0);
    if (parent_valid && known) continue;
    SkeletonPose::Segment& out = pose->segments[s];
    out.valid = false;
    out.local_valid = false;
    out.message = known ? seg.name + " turns with " + m.segment(seg.parent).name + ": " +
                              pose->segments[static_cast<size_t>(seg.parent)].message
                        : "no marker on " + seg.name + " or below it";
    --pose->num_valid_segments;
  }
  const std::vector<IkChain>& chains = m.skeleton().ik_chains();
  for (size_t c = 0; c < chains.size(); ++c) {
    SkeletonPose::Chain& out = pose->chains[c];
    const IkChain& chain = chains[c];
    for (int s : chain.segments) {
      const SkeletonPose::Segment& seg = pose->segments[static_cast<size_t>(s)];
      if (!seg.valid && out.valid) {
        out.valid = false;
        out.message = seg.message;
      }
    }
  }

  std::copy(impl.rotations.begin(), impl.rotations.end(), impl.previous_rotations.begin());
  std::copy(impl.root_mm, impl.root_mm + 3, impl.previous_root_mm);
  impl.have_previous = true;
  return Status::Ok();
}

const SkeletonTemplate& OptimizingSkeletonSolver::skeleton() const {
  return impl_->model.skeleton();
}
const SubjectCalibration& OptimizingSkeletonSolver::calibration() const {
  return impl_->model.calibration();
}
const SkeletonModel& OptimizingSkeletonSolver::model() const { return impl_->model; }
double OptimizingSkeletonSolver::last_cost() const { return impl_->last_cost; }
int OptimizingSkeletonSolver::last_iterations() const { return impl_->last_iterations; }

}  // namespace mocap
