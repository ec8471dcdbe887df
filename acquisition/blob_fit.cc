// SPDX-License-Identifier: Apache-2.0
// BlobFitter: tabulated blurred-disc profile, robust Levenberg-Marquardt on fixed-size normals.
#include "acquisition/blob_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

#include <Eigen/Dense>

namespace mocap::acquisition {
namespace {

// Variance of the unit pixel aperture projected on any line: (cos^2 + sin^2) / 12.
constexpr double kPixelVariance = 1.0 / 12.0;

// The profile table: t = (d - r) / s_e in [kTMin, kTMax] and kappa = s_e / r in [0, kKappaMax].
// Beyond |t| = 7 the profile is within 1e-11 of 0 or 1; kappa above 2 (a disc smaller than half
// the blur) no longer changes the image in a way a fit can tell from the blur.
constexpr double kTMin = -7.0;
constexpr double kTMax = 7.0;
constexpr double kKappaMax = 2.0;
// Bilinear interpolation error is at most h^2 / 8 times the second derivative: in t, with
// h = 0.02 and |d^2 D / dt^2| <= 0.25, 1.3e-5 of the amplitude (0.002 grey levels at 190).
// Along kappa D is smooth near the edge but, at a fixed t, the disc centre (t = -1 / kappa)
// moves by dt = dkappa / kappa^2, so small discs need a finer kappa step: 0.01 keeps the error
// below 1.5e-4 of the amplitude (worst at the centre of a disc of r = 2.6 s_e; 0.03 grey
// levels at 190), measured against the exact integral over the whole table.
constexpr int kStepsPerUnit = 50;
constexpr int kKappaStepsPerUnit = 100;
constexpr int kNumT = static_cast<int>((kTMax - kTMin) * kStepsPerUnit) + 1;
constexpr int kNumKappa = static_cast<int>(kKappaMax * kKappaStepsPerUnit) + 1;

// Smallest total blur: the pixel aperture alone (plus a little, so s_e^2 - 1/12 stays > 0).
const double kMinTotalBlurPx = std::sqrt(kPixelVariance) + 1e-3;
constexpr double kMaxTotalBlurPx = 5.0;
constexpr double kMinAmplitude = 1e-3;
// Converged when the centre moves less than this in an accepted step at the final loss scale.
constexpr double kPositionTolerancePx = 2e-4;
constexpr double kMadToSigma = 1.4826;  // Median absolute deviation of N(0, 1) is 1/1.4826.

// D at distance a from the centre of a disc of radius rho, both in units of the blur:
// D(a) = int_{-rho}^{rho} phi(u - a) erf(sqrt(rho^2 - u^2) / sqrt2) du (the Gaussian integrated
// across the chord in closed form), restricted to |u - a| <= 7.5 where phi matters, with
// u = rho sin(theta), which removes the square-root ends; midpoint rule in theta.
double ExactProfileUnitBlur(double a, double rho) {
  if (!(rho > 0)) return 0.0;
  constexpr double kReach = 7.5;
  constexpr int kSteps = 40;
  const double lo = std::max(-rho, a - kReach);
  const double hi = std::min(rho, a + kReach);
  if (lo >= hi) return 0.0;
  const double theta_lo = std::asin(std::clamp(lo / rho, -1.0, 1.0));
  const double theta_hi = std::asin(std::clamp(hi / rho, -1.0, 1.0));
  const double step = (theta_hi - theta_lo) / kSteps;
  const double norm = 1.0 / std::sqrt(2.0 * std::numbers::pi);
  double sum = 0.0;
  for (int j = 0; j < kSteps; ++j) {
    const double theta = theta_lo + (j + 0.5) * step;
    const double u = rho * std::sin(theta);
    const double half_chord = rho * std::cos(theta);
    const double e = u - a;
    sum += norm * std::exp(-0.5 * e * e) * std::erf(half_chord / std::numbers::sqrt2) * half_chord;
  }
  return sum * step;
}

class ProfileTable {
 public:
  // Built on first use: 140k exact integrals, about 150 ms once per process.
  static const ProfileTable& Get() {
    static const ProfileTable table;
    return table;
  }

  // D and its partial derivatives in t and kappa (those of the bilinear interpolant).
  void Eval(double t, double kappa, double* d, double* d_t, double* d_kappa) const {
    double ft = (t - kTMin) * kStepsPerUnit;
    double slope_t = kStepsPerUnit;
    if (ft <= 0.0) {
      ft = 0.0;
      slope_t = 0.0;
    } else if (ft >= kNumT - 1) {
      ft = kNumT - 1;
      slope_t = 0.0;
    }
    double fk = kappa * kKappaStepsPerUnit;
    double slope_k = kKappaStepsPerUnit;
    if (fk <= 0.0) {
      fk = 0.0;
      slope_k = 0.0;
    } else if (fk >= kNumKappa - 1) {
      fk = kNumKappa - 1;
      slope_k = 0.0;
    }
    const int it = std::min(static_cast<int>(ft), kNumT - 2);
    const int ik = std::min(static_cast<int>(fk), kNumKappa - 2);
    const double wt = ft - it;
    const double wk = fk - ik;
    const float* row0 = &values_[static_cast<size_t>(ik) * kNumT + static_cast<size_t>(it)];
    const float* row1 = row0 + kNumT;
    const double v00 = row0[0], v01 = row0[1], v10 = row1[0], v11 = row1[1];
    const double lower = v00 + wt * (v01 - v00);
    const double upper = v10 + wt * (v11 - v10);
    *d = lower + wk * (upper - lower);
    *d_t = ((1.0 - wk) * (v01 - v00) + wk * (v11 - v10)) * slope_t;
    *d_kappa = (upper - lower) * slope_k;
  }

 private:
  ProfileTable() : values_(static_cast<size_t>(kNumT) * kNumKappa) {
    for (int k = 0; k < kNumKappa; ++k) {
      const double kappa = static_cast<double>(k) / kKappaStepsPerUnit;
      for (int i = 0; i < kNumT; ++i) {
        const double t = kTMin + static_cast<double>(i) / kStepsPerUnit;
        double value;
        if (k == 0) {
          value = 0.5 * std::erfc(t / std::numbers::sqrt2);  // A straight edge.
        } else {
          // D is even in the distance, so t < -1 / kappa (a negative distance) mirrors: the
          // table stays smooth across the disc centre.
          const double rho = 1.0 / kappa;
          value = ExactProfileUnitBlur(std::abs(t + rho), rho);
        }
        values_[static_cast<size_t>(k) * kNumT + static_cast<size_t>(i)] =
            static_cast<float>(value);
      }
    }
  }

  std::vector<float> values_;  // kNumKappa rows of kNumT.
};

// D of one disc at one pixel and its derivatives in the disc's centre, radius and total blur.
struct DiscTerm {
  double value, d_cx, d_cy, d_r, d_s;
};

inline DiscTerm EvalDisc(const ProfileTable& table, double dx, double dy, double r, double s) {
  const double d = std::sqrt(dx * dx + dy * dy);
  const double inv_s = 1.0 / s;
  const double t = (d - r) * inv_s;
  if (t >= kTMax) return DiscTerm{0, 0, 0, 0, 0};  // Outside the blurred edge.
  const double kappa = s / r;
  double p, p_t, p_k;
  table.Eval(t, kappa, &p, &p_t, &p_k);
  DiscTerm term;
  term.value = p;
  const double g = d > 1e-9 ? -p_t * inv_s / d : 0.0;  // dt/dcx = -(dx / d) / s.
  term.d_cx = g * dx;
  term.d_cy = g * dy;
  term.d_r = -p_t * inv_s - p_k * kappa / r;
  term.d_s = -p_t * t * inv_s + p_k / r;
  return term;
}

Status RangeError(const char* field, const std::string& range, double value) {
  return Status::Error(std::string("blob fit options: '") + field + "' must be " + range +
                       ", got " + std::to_string(value));
}

double Median(std::vector<float>* values, size_t n) {
  auto middle = values->begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(values->begin(), middle, values->begin() + static_cast<std::ptrdiff_t>(n));
  return *middle;
}

// The robust loss, with its IRLS weight rho'(r) / r from Cost(). Residuals below the model
// (darker: an occluder) use Welsch's loss rho(r) = c^2 / 2 (1 - exp(-r^2 / c^2)) (Dennis &
// Welsch 1978), whose influence vanishes exponentially: the pixels along a blurred occluder
// edge, with residuals of a few c, would each still pull with ~c / 2 under a Cauchy loss and
// bias the centre towards the visible side (0.15 px on a 25 % cut at r = 6 px), not under
// Welsch's. Residuals above the model use Cauchy's rho(r) = c^2 / 2 log(1 + r^2 / c^2) with the
// wider bright scale: light the model lacks keeps some pull, so the fit grows into a rim its
// start missed. At c = 3 sigma both keep about 95 % of the least-squares efficiency on
// Gaussian noise.
struct LossScales {
  LossScales(double c_dark, double c_bright)
      : dark2(c_dark * c_dark), bright2(c_bright * c_bright) {}
  double Cost(double r, double* weight) const {
    if (r < 0) {
      const double e = std::exp(-r * r / dark2);
      *weight = e;
      return 0.5 * dark2 * (1.0 - e);
    }
    const double u = r * r / bright2;
    *weight = 1.0 / (1.0 + u);
    return 0.5 * bright2 * std::log1p(u);
  }
  double dark2, bright2;
};

template <int N>
struct Normals {
  Eigen::Matrix<double, N, N> jtj;
  Eigen::Matrix<double, N, 1> jtr;
};

struct SolveSummary {
  BlobFitTermination termination = BlobFitTermination::kMaxIterations;
  int iterations = 0;
  double noise = 0.0;
  double rms = 0.0;
  double weighted_variance = 0.0;  // sum w r^2 / (n - p): scales the covariance.
};

// Robust Levenberg-Marquardt over the window. model(x, y, theta, &grad) returns the predicted
// level at pixel (x, y) and fills d level / d theta; clamp(theta) projects onto the box of valid
// parameters. blur_index: parameter held fixed when !fit_blur. position_indices: the centre
// coordinates that decide convergence.
template <int N, typename Model, typename Clamp>
SolveSummary Solve(const BlobFitOptions& options, int x0, int y0, int width, int height,
                   const std::vector<float>& level, std::vector<float>* residual,
                   std::vector<float>* trial_residual, std::vector<float>* scratch,
                   double amplitude0, int blur_index, const int* position_indices,
                   int num_positions, const Model& model, const Clamp& clamp,
                   Eigen::Matrix<double, N, 1>* theta, Eigen::Matrix<double, N, N>* covariance) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);

  // One pass: residuals into *out, robust cost, and the weighted normal equations. Residuals
  // below the model (darker: an occluder) use the loss scale c, those above it (brighter) at
  // least c_bright (see BlobFitOptions::bright_scale).
  const double c_bright_floor = options.bright_scale * amplitude0;
  const auto pass = [&](const Vec& params, double c, std::vector<float>* out, Normals<N>* normals) {
    const LossScales loss(c, std::max(c, c_bright_floor));
    normals->jtj.setZero();
    normals->jtr.setZero();
    double cost = 0.0;
    Vec grad;
    size_t i = 0;
    for (int y = 0; y < height; ++y) {
      const double py = y0 + y;
      for (int x = 0; x < width; ++x, ++i) {
        const double value = model(static_cast<double>(x0 + x), py, params, &grad);
        const double r = level[i] - value;
        (*out)[i] = static_cast<float>(r);
        double w;
        cost += loss.Cost(r, &w);
        // A full fixed-size outer product: vectorised, and faster than a triangular
        // rankUpdate at these sizes.
        normals->jtj.noalias() += (w * grad) * grad.transpose();
        normals->jtr += (w * r) * grad;
      }
    }
    return cost;
  };
  const auto cost_of = [&](const std::vector<float>& r, double c) {
    const LossScales loss(c, std::max(c, c_bright_floor));
    double cost = 0.0, w;
    for (size_t i = 0; i < n; ++i) cost += loss.Cost(r[i], &w);
    return cost;
  };
  const auto noise_of = [&](const std::vector<float>& r) {
    for (size_t i = 0; i < n; ++i) (*scratch)[i] = std::abs(r[i]);
    return std::max(options.min_noise, kMadToSigma * Median(scratch, n));
  };

  SolveSummary summary;
  // The loss scale starts wide (half the amplitude: an occluded or missing rim still pulls)
  // and narrows to robust_scale x noise.
  double c = std::max(0.5 * amplitude0, options.robust_scale * options.min_noise);
  Normals<N> normals, trial;
  double cost = pass(*theta, c, residual, &normals);
  summary.iterations = 1;
  double noise = noise_of(*residual);
  double lambda = 1e-3;
  bool converged = false;
  while (summary.iterations < options.max_iterations) {
    Mat a = normals.jtj;
    Vec b = normals.jtr;
    if (!options.fit_blur) {
      a.row(blur_index).setZero();
      a.col(blur_index).setZero();
      a(blur_index, blur_index) = 1.0;
      b[blur_index] = 0.0;
    }
    for (int k = 0; k < N; ++k) a(k, k) += lambda * a(k, k) + 1e-12;
    const Vec delta = a.ldlt().solve(b);
    if (!delta.allFinite()) {
      summary.termination = BlobFitTermination::kDiverged;
      return summary;
    }
    Vec candidate = *theta + delta;
    clamp(&candidate);
    // The scale never widens again: a noise estimate that grows by a few percent must not
    // undo the accepted steps.
    const double c_floor = options.robust_scale * noise;
    const double c_new = std::min(c, std::max(c_floor, 0.5 * c));
    const bool at_final_scale = c_new <= c_floor * (1.0 + 1e-9);
    const double trial_cost = pass(candidate, c_new, trial_residual, &trial);
    ++summary.iterations;
    const double reference = c_new == c ? cost : cost_of(*residual, c_new);
    double moved = 0.0;
    for (int k = 0; k < num_positions; ++k) {
      moved =
          std::max(moved, std::abs(candidate[position_indices[k]] - (*theta)[position_indices[k]]));
    }
    if (trial_cost <= reference) {
      *theta = candidate;
      std::swap(normals, trial);
      std::swap(*residual, *trial_residual);
      cost = trial_cost;
      c = c_new;
      noise = noise_of(*residual);
      lambda = std::max(1e-9, lambda * 0.3);
      if (at_final_scale && moved < kPositionTolerancePx) {
        converged = true;
        break;
      }
    } else {
      // A rejected step this small means the minimum is found (within the resolution of the
      // tabulated profile, whose interpolant is only piecewise smooth).
      if (at_final_scale && moved < kPositionTolerancePx) {
        converged = true;
        break;
      }
      lambda *= 10.0;
      if (lambda > 1e10) break;
    }
  }
  summary.termination =
      converged ? BlobFitTermination::kConverged : BlobFitTermination::kMaxIterations;
  summary.noise = noise;

  double sum_sq = 0.0, sum_w_sq = 0.0;
  const LossScales loss(c, std::max(c, c_bright_floor));
  for (size_t i = 0; i < n; ++i) {
    const double r = (*residual)[i];
    double w;
    loss.Cost(r, &w);
    sum_sq += r * r;
    sum_w_sq += w * r * r;
  }
  summary.rms = std::sqrt(sum_sq / static_cast<double>(n));
  const int free_params = options.fit_blur ? N : N - 1;
  summary.weighted_variance =
      sum_w_sq / std::max(1.0, static_cast<double>(n) - static_cast<double>(free_params));
  Mat a = normals.jtj;
  if (!options.fit_blur) {
    a.row(blur_index).setZero();
    a.col(blur_index).setZero();
    a(blur_index, blur_index) = 1.0;
  }
  *covariance = summary.weighted_variance * a.inverse();
  if (!theta->allFinite() || !covariance->allFinite()) {
    summary.termination = BlobFitTermination::kDiverged;
  }
  return summary;
}

// Clamps a radius, total blur and amplitude into the model's valid box (the table covers
// kappa = s / r <= kKappaMax).
inline void ClampDisc(double* r, double* a, double s) {
  *r = std::max(*r, s / kKappaMax);
  *a = std::max(*a, kMinAmplitude);
}

}  // namespace

namespace blob_fit_internal {

double TabulatedDiscProfile(double d_px, double radius_px, double total_blur_px) {
  const double t = (d_px - radius_px) / total_blur_px;
  if (t >= kTMax) return 0.0;
  double p, p_t, p_k;
  ProfileTable::Get().Eval(t, total_blur_px / radius_px, &p, &p_t, &p_k);
  return p;
}

double ExactDiscProfile(double d_px, double radius_px, double total_blur_px) {
  return ExactProfileUnitBlur(std::abs(d_px) / total_blur_px, radius_px / total_blur_px);
}

}  // namespace blob_fit_internal

Status BlobFitOptions::Check() const {
  if (margin_px < 1 || margin_px > 32) return RangeError("margin_px", "in 1..32", margin_px);
  if (!(blur_px >= 0 && blur_px <= 4)) return RangeError("blur_px", "in 0..4", blur_px);
  if (!(robust_scale > 0 && std::isfinite(robust_scale))) {
    return RangeError("robust_scale", "positive", robust_scale);
  }
  if (!(bright_scale >= 0 && std::isfinite(bright_scale))) {
    return RangeError("bright_scale", "zero or positive", bright_scale);
  }
  if (!(min_noise > 0 && std::isfinite(min_noise))) {
    return RangeError("min_noise", "positive", min_noise);
  }
  if (max_iterations < 2 || max_iterations > 200) {
    return RangeError("max_iterations", "in 2..200", max_iterations);
  }
  if (!(max_shift_px > 0 && std::isfinite(max_shift_px))) {
    return RangeError("max_shift_px", "positive", max_shift_px);
  }
  if (!(min_radius_px >= 0 && std::isfinite(min_radius_px))) {
    return RangeError("min_radius_px", "zero or positive", min_radius_px);
  }
  if (!(max_radius_ratio >= 1 && std::isfinite(max_radius_ratio))) {
    return RangeError("max_radius_ratio", "at least 1", max_radius_ratio);
  }
  if (!(min_contrast >= 0 && std::isfinite(min_contrast))) {
    return RangeError("min_contrast", "zero or positive", min_contrast);
  }
  if (!(max_sigma_xy_px > 0)) return RangeError("max_sigma_xy_px", "positive", max_sigma_xy_px);
  if (max_window_px < 5 || max_window_px > 1024) {
    return RangeError("max_window_px", "in 5..1024", max_window_px);
  }
  return Status::Ok();
}

BlobFitter::BlobFitter(BlobFitOptions options) : options_(std::move(options)) {
  ProfileTable::Get();  // Build the table here rather than inside the first frame.
}

bool BlobFitter::LoadWindow(const ImageView& image, int mono16_bits, double x_lo, double x_hi,
                            double y_lo, double y_hi) {
  if (image.empty()) return false;
  const bool mono16 = image.format == PixelFormat::kMono16;
  if (!mono16 && image.format != PixelFormat::kMono8) return false;
  if (image.stride_bytes < image.width * (mono16 ? 2 : 1)) return false;
  if (!(std::isfinite(x_lo) && std::isfinite(x_hi) && std::isfinite(y_lo) && std::isfinite(y_hi))) {
    return false;
  }
  const double max_side = options_.max_window_px;
  if (x_hi - x_lo > max_side || y_hi - y_lo > max_side) return false;
  // Bounds as doubles first: a start far outside the image must not overflow an int.
  const double fx0 = std::floor(x_lo), fx1 = std::ceil(x_hi);
  const double fy0 = std::floor(y_lo), fy1 = std::ceil(y_hi);
  if (fx1 < 0 || fy1 < 0 || fx0 > image.width - 1 || fy0 > image.height - 1) return false;
  const int x0 = static_cast<int>(std::max(0.0, fx0));
  const int y0 = static_cast<int>(std::max(0.0, fy0));
  const int x1 = static_cast<int>(std::min<double>(image.width - 1, fx1));
  const int y1 = static_cast<int>(std::min<double>(image.height - 1, fy1));
  window_.clipped = fx0 < 0 || fy0 < 0 || fx1 > image.width - 1 || fy1 > image.height - 1;
  window_.x0 = x0;
  window_.y0 = y0;
  window_.width = x1 - x0 + 1;
  window_.height = y1 - y0 + 1;
  if (window_.width < 3 || window_.height < 3) return false;
  const size_t n = static_cast<size_t>(window_.width) * static_cast<size_t>(window_.height);
  // Grows to the largest window seen, then stays: no allocation in steady state.
  if (window_.level.size() < n) {
    window_.level.resize(n);
    window_.residual.resize(n);
    window_.trial.resize(n);
    window_.scratch.resize(n);
  }
  const int bits = std::clamp(mono16_bits, 8, 16);
  const double to_mono8 = mono16 ? 1.0 / static_cast<double>(1 << (bits - 8)) : 1.0;
  size_t i = 0;
  for (int y = y0; y <= y1; ++y) {
    const uint8_t* row = image.Row(y);
    for (int x = x0; x <= x1; ++x, ++i) {
      const int value =
          mono16 ? (static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8))
                 : static_cast<int>(row[x]);
      window_.level[i] = static_cast<float>(value * to_mono8);
    }
  }
  return true;
}

namespace {

// Background: the mean of the window's outer ring (beyond the disc at the start).
double RingMean(const std::vector<float>& level, int width, int height) {
  double sum = 0.0;
  int count = 0;
  for (int x = 0; x < width; ++x) {
    sum += level[static_cast<size_t>(x)];
    sum += level[static_cast<size_t>(height - 1) * width + static_cast<size_t>(x)];
    count += 2;
  }
  for (int y = 1; y + 1 < height; ++y) {
    sum += level[static_cast<size_t>(y) * width];
    sum += level[static_cast<size_t>(y) * width + static_cast<size_t>(width - 1)];
    count += 2;
  }
  return sum / count;
}

// Mean level of the 3 x 3 pixels around (x, y) (window coordinates, clipped).
double LocalMean(const std::vector<float>& level, int width, int height, double x, double y) {
  const int cx = std::clamp(static_cast<int>(std::lround(x)), 0, width - 1);
  const int cy = std::clamp(static_cast<int>(std::lround(y)), 0, height - 1);
  double sum = 0.0;
  int count = 0;
  for (int yy = std::max(0, cy - 1); yy <= std::min(height - 1, cy + 1); ++yy) {
    for (int xx = std::max(0, cx - 1); xx <= std::min(width - 1, cx + 1); ++xx) {
      sum += level[static_cast<size_t>(yy) * width + static_cast<size_t>(xx)];
      ++count;
    }
  }
  return sum / count;
}

}  // namespace

bool BlobFitter::Plausible(const BlobFitResult& fit, const BlobFitStart& start) const {
  if (fit.termination != BlobFitTermination::kConverged &&
      fit.termination != BlobFitTermination::kMaxIterations) {
    return false;
  }
  const double shift = std::hypot(fit.x_px - start.x_px, fit.y_px - start.y_px);
  if (!(shift <= options_.max_shift_px + 0.5 * start.radius_px)) return false;
  if (!(fit.radius_px >= options_.min_radius_px)) return false;
  if (!(fit.radius_px <= options_.max_radius_ratio * start.radius_px &&
        fit.radius_px * options_.max_radius_ratio >= start.radius_px)) {
    return false;
  }
  if (!(fit.amplitude >= options_.min_contrast * fit.noise)) return false;
  if (!(fit.sigma_xy_px <= options_.max_sigma_xy_px)) return false;
  // The centre must lie on a pixel of the window (not extrapolated beyond it).
  return fit.x_px >= window_.x0 - 0.5 && fit.x_px <= window_.x0 + window_.width - 0.5 &&
         fit.y_px >= window_.y0 - 0.5 && fit.y_px <= window_.y0 + window_.height - 0.5;
}

namespace {

// Optical blur from the total one (the pixel aperture's variance removed).
double OpticalBlur(double total_blur_px) {
  return std::sqrt(std::max(0.0, total_blur_px * total_blur_px - kPixelVariance));
}

}  // namespace

BlobFitResult BlobFitter::FitOne(const ImageView& image, int mono16_bits, double x0_px,
                                 double y0_px, double r0_px) {
  BlobFitResult result;
  result.x_px = x0_px;
  result.y_px = y0_px;
  result.radius_px = r0_px;
  if (!(r0_px > 0 && std::isfinite(r0_px) && std::isfinite(x0_px) && std::isfinite(y0_px))) {
    return result;
  }
  const double half = r0_px + options_.margin_px;
  if (!LoadWindow(image, mono16_bits, x0_px - half, x0_px + half, y0_px - half, y0_px + half)) {
    return result;
  }
  result.clipped = window_.clipped;
  constexpr int kN = 6;  // cx, cy, r, A, b, s_e.
  using Vec = Eigen::Matrix<double, kN, 1>;
  if (window_.width * window_.height < 3 * kN) return result;

  const ProfileTable& table = ProfileTable::Get();
  const double b0 = RingMean(window_.level, window_.width, window_.height);
  const double a0 = std::max(1.0, LocalMean(window_.level, window_.width, window_.height,
                                            x0_px - window_.x0, y0_px - window_.y0) -
                                      b0);
  Vec theta;
  theta << x0_px, y0_px, std::max(r0_px, 0.5), a0, b0,
      std::max(kMinTotalBlurPx, std::sqrt(options_.blur_px * options_.blur_px + kPixelVariance));
  const auto model = [&table](double px, double py, const Vec& p, Vec* grad) {
    const DiscTerm d = EvalDisc(table, px - p[0], py - p[1], p[2], p[5]);
    const double a = p[3];
    *grad << a * d.d_cx, a * d.d_cy, a * d.d_r, d.value, 1.0, a * d.d_s;
    return p[4] + a * d.value;
  };
  const auto clamp = [](Vec* p) {
    (*p)[5] = std::clamp((*p)[5], kMinTotalBlurPx, kMaxTotalBlurPx);
    ClampDisc(&(*p)[2], &(*p)[3], (*p)[5]);
  };
  constexpr int kPositions[2] = {0, 1};
  Eigen::Matrix<double, kN, kN> covariance;
  const SolveSummary summary =
      Solve<kN>(options_, window_.x0, window_.y0, window_.width, window_.height, window_.level,
                &window_.residual, &window_.trial, &window_.scratch, a0, 5, kPositions, 2, model,
                clamp, &theta, &covariance);
  result.termination = summary.termination;
  result.iterations = summary.iterations;
  if (summary.termination == BlobFitTermination::kDiverged) return result;
  result.x_px = theta[0];
  result.y_px = theta[1];
  result.radius_px = theta[2];
  result.amplitude = theta[3];
  result.background = theta[4];
  result.blur_px = OpticalBlur(theta[5]);
  result.sigma_xy_px = std::sqrt(std::max(0.0, covariance(0, 0) + covariance(1, 1)));
  result.rms = summary.rms;
  result.noise = summary.noise;
  result.ok = Plausible(result, BlobFitStart{x0_px, y0_px, r0_px});
  return result;
}

bool BlobFitter::FitTwo(const ImageView& image, int mono16_bits, const BlobFitStart start[2],
                        BlobFitResult out[2]) {
  for (int k = 0; k < 2; ++k) {
    out[k] = BlobFitResult{};
    out[k].x_px = start[k].x_px;
    out[k].y_px = start[k].y_px;
    out[k].radius_px = start[k].radius_px;
  }
  for (int k = 0; k < 2; ++k) {
    if (!(start[k].radius_px > 0 && std::isfinite(start[k].radius_px) &&
          std::isfinite(start[k].x_px) && std::isfinite(start[k].y_px))) {
      return false;
    }
  }
  const double m = options_.margin_px;
  const double x_lo =
      std::min(start[0].x_px - start[0].radius_px, start[1].x_px - start[1].radius_px) - m;
  const double x_hi =
      std::max(start[0].x_px + start[0].radius_px, start[1].x_px + start[1].radius_px) + m;
  const double y_lo =
      std::min(start[0].y_px - start[0].radius_px, start[1].y_px - start[1].radius_px) - m;
  const double y_hi =
      std::max(start[0].y_px + start[0].radius_px, start[1].y_px + start[1].radius_px) + m;
  if (!LoadWindow(image, mono16_bits, x_lo, x_hi, y_lo, y_hi)) return false;
  constexpr int kN = 10;  // c1x, c1y, r1, A1, c2x, c2y, r2, A2, b, s_e.
  using Vec = Eigen::Matrix<double, kN, 1>;
  if (window_.width * window_.height < 3 * kN) return false;

  const ProfileTable& table = ProfileTable::Get();
  const double b0 = RingMean(window_.level, window_.width, window_.height);
  double a0[2];
  for (int k = 0; k < 2; ++k) {
    a0[k] = std::max(1.0, LocalMean(window_.level, window_.width, window_.height,
                                    start[k].x_px - window_.x0, start[k].y_px - window_.y0) -
                              b0);
  }
  Vec theta;
  theta << start[0].x_px, start[0].y_px, std::max(start[0].radius_px, 0.5), a0[0], start[1].x_px,
      start[1].y_px, std::max(start[1].radius_px, 0.5), a0[1], b0,
      std::max(kMinTotalBlurPx, std::sqrt(options_.blur_px * options_.blur_px + kPixelVariance));
  const bool adds = options_.overlap_adds;
  const auto model = [&table, adds](double px, double py, const Vec& p, Vec* grad) {
    const DiscTerm d1 = EvalDisc(table, px - p[0], py - p[1], p[2], p[9]);
    const DiscTerm d2 = EvalDisc(table, px - p[4], py - p[5], p[6], p[9]);
    const double a1 = p[3], a2 = p[7];
    // Occlusion: the lens where both discs overlap shows one marker, not their sum. With
    // g = sqrt(A1 A2) two equal markers give the union of two sharp discs, A (D1 + D2 - D1 D2).
    const double g = adds ? 0.0 : std::sqrt(a1 * a2);
    const double dl_dd1 = a1 - g * d2.value;  // d level / d D1.
    const double dl_dd2 = a2 - g * d1.value;
    const double overlap = d1.value * d2.value;
    const double dg_da1 = adds ? 0.0 : 0.5 * g / a1;
    const double dg_da2 = adds ? 0.0 : 0.5 * g / a2;
    *grad << dl_dd1 * d1.d_cx, dl_dd1 * d1.d_cy, dl_dd1 * d1.d_r, d1.value - dg_da1 * overlap,
        dl_dd2 * d2.d_cx, dl_dd2 * d2.d_cy, dl_dd2 * d2.d_r, d2.value - dg_da2 * overlap, 1.0,
        dl_dd1 * d1.d_s + dl_dd2 * d2.d_s;
    return p[8] + a1 * d1.value + a2 * d2.value - g * overlap;
  };
  const auto clamp = [](Vec* p) {
    (*p)[9] = std::clamp((*p)[9], kMinTotalBlurPx, kMaxTotalBlurPx);
    ClampDisc(&(*p)[2], &(*p)[3], (*p)[9]);
    ClampDisc(&(*p)[6], &(*p)[7], (*p)[9]);
  };
  constexpr int kPositions[4] = {0, 1, 4, 5};
  Eigen::Matrix<double, kN, kN> covariance;
  const SolveSummary summary =
      Solve<kN>(options_, window_.x0, window_.y0, window_.width, window_.height, window_.level,
                &window_.residual, &window_.trial, &window_.scratch, std::max(a0[0], a0[1]), 9,
                kPositions, 4, model, clamp, &theta, &covariance);
  bool all_ok = true;
  for (int k = 0; k < 2; ++k) {
    BlobFitResult& r = out[k];
    r.termination = summary.termination;
    r.iterations = summary.iterations;
    r.clipped = window_.clipped;
    if (summary.termination == BlobFitTermination::kDiverged) {
      all_ok = false;
      continue;
    }
    const int o = 4 * k;
    r.x_px = theta[o];
    r.y_px = theta[o + 1];
    r.radius_px = theta[o + 2];
    r.amplitude = theta[o + 3];
    r.background = theta[8];
    r.blur_px = OpticalBlur(theta[9]);
    r.sigma_xy_px = std::sqrt(std::max(0.0, covariance(o, o) + covariance(o + 1, o + 1)));
    r.rms = summary.rms;
    r.noise = summary.noise;
    r.ok = Plausible(r, start[k]);
    all_ok = all_ok && r.ok;
  }
  // Two fits that landed on the same marker explain one, not two.
  if (all_ok && std::hypot(out[0].x_px - out[1].x_px, out[0].y_px - out[1].y_px) <
                    0.5 * std::min(out[0].radius_px, out[1].radius_px)) {
    out[0].ok = out[1].ok = false;
    all_ok = false;
  }
  return all_ok;
}

}  // namespace mocap::acquisition
