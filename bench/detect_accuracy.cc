// SPDX-License-Identifier: Apache-2.0
// detect_accuracy: centroid RMSE of MarkerDetector and of an OpenCV baseline against the
// Cramér–Rao lower bound, on markers rendered at known sub-pixel positions.
//
// Image model (the same one renders the images and defines the bound):
//   mu_i(x0, y0, A, b) = b + A * (1 / |pixel i|) * integral over pixel i of P(|p - c|)
// where c = (x0, y0) and P(d) is a uniform disc of radius r convolved with an isotropic
// Gaussian PSF of standard deviation s, evaluated at distance d from the disc centre. P is the
// complement of Marcum's Q1(d/s, r/s); it is tabulated from an exact 1D integral (below), and
// the pixel integral is a midpoint rule on a kSubsamples x kSubsamples grid inside the pixel.
// Each observed pixel is mu_i + n_i, n_i ~ N(0, sigma^2), then rounded to the integer grey
// grid and clamped to the Mono8 range (or, with --mono16, to 1/256 of a grey level, so the
// quantisation that the bound ignores is negligible).
//
// Bound: theta = (x0, y0, A, b), Fisher information I = (1/sigma^2) sum_i grad mu_i grad mu_i^T
// (x0, y0 derivatives by central differences of the model, A and b derivatives exact), CRLB
// of the position = sqrt([I^-1]_00 + [I^-1]_11) (Kay, "Fundamentals of Statistical Signal
// Processing: Estimation Theory", 1993, ch. 3). The bound depends on where the centre falls
// inside its pixel, so it is averaged (as a mean squared error) over a 5 x 5 grid of offsets,
// matching the uniform offsets of the trials.
//
// --fit N adds a maximum-likelihood reference (a least-squares fit of this same model) on the
// first N images per setting, to show where a model fit closes the gap to the bound.
// Method and measured table: docs/detection.md.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "acquisition/blob_fit.h"
#include "acquisition/marker_detector.h"
#include "core/types.h"

namespace {

using mocap::Centroid;
using mocap::ImageView;
using mocap::PixelFormat;
using mocap::acquisition::BlobFitOptions;
using mocap::acquisition::BlobFitResult;
using mocap::acquisition::BlobFitStart;
using mocap::acquisition::BlobFitter;
using mocap::acquisition::DetectorOptions;
using mocap::acquisition::MarkerDetector;

constexpr double kBackground = 10.0;
// Disc amplitude: a large sharp disc peaks at background + amplitude = 200, well below 255
// even with 4 sigma of noise at sigma 8, so no pixel saturates and the bound applies.
constexpr double kAmplitude = 190.0;
// Subsamples per pixel side for the pixel integral. With s >= 0.5 px the integrand is smooth:
// the 16 x 16 midpoint rule agrees with a 256 x 256 one within 0.04 grey levels at s = 0.5 and
// 0.005 at s = 1 (edge pixels, amplitude 190), far below the noise; and the same rule renders
// the images and defines the bound, so the comparison is consistent either way.
constexpr int kSubsamples = 16;
// Beyond r + kTailSigmas * s the blurred disc is below 1e-9 of its amplitude.
constexpr double kTailSigmas = 6.0;
// Step of the tabulated radial profile; linear interpolation error ~ step^2 / 8 * P''.
constexpr double kProfileStepPx = 0.002;
constexpr uint64_t kSeed = 20261214;

// Radial profile of a disc of radius r blurred by a Gaussian of sigma s, tabulated in d.
class DiscProfile {
 public:
  DiscProfile(double radius_px, double blur_px) : radius_px_(radius_px) {
    extent_px_ = radius_px + kTailSigmas * blur_px;
    const int n = static_cast<int>(std::ceil(extent_px_ / kProfileStepPx)) + 2;
    table_.resize(static_cast<size_t>(n));
    // P(d) = integral over the disc of the 2D Gaussian centred at (d, 0). Integrating y in
    // closed form leaves P(d) = int_{-r}^{r} g_s(u - d) erf(sqrt(r^2 - u^2) / (sqrt2 s)) du;
    // u = r sin t removes the square-root singularity at the ends (midpoint rule in t).
    constexpr int kSteps = 4000;
    const double dt = std::numbers::pi / kSteps;
    const double norm = 1.0 / (std::sqrt(2.0 * std::numbers::pi) * blur_px);
    for (int k = 0; k < n; ++k) {
      const double d = k * kProfileStepPx;
      double sum = 0.0;
      for (int j = 0; j < kSteps; ++j) {
        const double t = -0.5 * std::numbers::pi + (j + 0.5) * dt;
        const double u = radius_px * std::sin(t);
        const double half_chord = radius_px * std::cos(t);
        const double e = (u - d) / blur_px;
        sum += norm * std::exp(-0.5 * e * e) *
               std::erf(half_chord / (std::numbers::sqrt2 * blur_px)) * half_chord;
      }
      table_[static_cast<size_t>(k)] = sum * dt;
    }
  }

  double extent_px() const { return extent_px_; }
  double radius_px() const { return radius_px_; }

  double operator()(double d) const {
    if (d >= extent_px_) return 0.0;
    const double f = d / kProfileStepPx;
    const size_t k = static_cast<size_t>(f);
    const double w = f - static_cast<double>(k);
    return table_[k] + w * (table_[k + 1] - table_[k]);
  }

  // dP/dd, consistent with the linear interpolation of operator().
  double Slope(double d) const {
    if (d >= extent_px_) return 0.0;
    const size_t k = static_cast<size_t>(d / kProfileStepPx);
    return (table_[k + 1] - table_[k]) / kProfileStepPx;
  }

 private:
  double radius_px_;
  double extent_px_;
  std::vector<double> table_;
};

// Renders the expected image b + A * (pixel-integrated profile) of a marker centred at
// (cx, cy) into a width x height buffer (row-major, no padding).
void RenderMean(const DiscProfile& profile, double cx, double cy, double amplitude,
                double background, int width, int height, std::vector<double>* image) {
  image->assign(static_cast<size_t>(width) * static_cast<size_t>(height), background);
  const double reach = profile.extent_px() + 1.0;
  const int x_lo = std::max(0, static_cast<int>(std::floor(cx - reach)));
  const int x_hi = std::min(width - 1, static_cast<int>(std::ceil(cx + reach)));
  const int y_lo = std::max(0, static_cast<int>(std::floor(cy - reach)));
  const int y_hi = std::min(height - 1, static_cast<int>(std::ceil(cy + reach)));
  constexpr double kStep = 1.0 / kSubsamples;
  const double scale = amplitude / (kSubsamples * kSubsamples);
  for (int y = y_lo; y <= y_hi; ++y) {
    for (int x = x_lo; x <= x_hi; ++x) {
      double sum = 0.0;
      for (int j = 0; j < kSubsamples; ++j) {
        const double dy = y - 0.5 + (j + 0.5) * kStep - cy;
        for (int i = 0; i < kSubsamples; ++i) {
          const double dx = x - 0.5 + (i + 0.5) * kStep - cx;
          sum += profile(std::sqrt(dx * dx + dy * dy));
        }
      }
      (*image)[static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)] +=
          scale * sum;
    }
  }
}

// Mean squared position error bound at unit noise sigma, averaged over a grid of sub-pixel
// offsets; the bound for noise sigma is sigma^2 times this.
double PositionCrlbAtUnitSigma(const DiscProfile& profile, int size, double centre) {
  constexpr int kGrid = 5;
  constexpr double kStepPx = 1e-2;  // Central difference step for d mu / d x0, d mu / d y0.
  std::vector<double> unit, xp, xm, yp, ym;
  double sum = 0.0;
  for (int gy = 0; gy < kGrid; ++gy) {
    for (int gx = 0; gx < kGrid; ++gx) {
      const double cx = centre + (gx + 0.5) / kGrid - 0.5;
      const double cy = centre + (gy + 0.5) / kGrid - 0.5;
      // A = 1, b = 0 gives the pixel-integrated profile itself, which is d mu / d A.
      RenderMean(profile, cx, cy, 1.0, 0.0, size, size, &unit);
      RenderMean(profile, cx + kStepPx, cy, kAmplitude, 0.0, size, size, &xp);
      RenderMean(profile, cx - kStepPx, cy, kAmplitude, 0.0, size, size, &xm);
      RenderMean(profile, cx, cy + kStepPx, kAmplitude, 0.0, size, size, &yp);
      RenderMean(profile, cx, cy - kStepPx, kAmplitude, 0.0, size, size, &ym);
      Eigen::Matrix4d fisher = Eigen::Matrix4d::Zero();
      for (size_t i = 0; i < unit.size(); ++i) {
        const Eigen::Vector4d grad((xp[i] - xm[i]) / (2 * kStepPx), (yp[i] - ym[i]) / (2 * kStepPx),
                                   unit[i], 1.0);
        fisher += grad * grad.transpose();
      }
      const Eigen::Matrix4d covariance = fisher.inverse();
      sum += covariance(0, 0) + covariance(1, 1);
    }
  }
  return sum / (kGrid * kGrid);
}

struct Setting {
  double radius_px;
  double blur_px;
  double noise_sigma;
};

struct Row {
  Setting setting;
  int threshold;
  int trials;
  int ours_found;
  int opencv_found;
  double ours_rmse_px;
  double opencv_rmse_px;
  double crlb_px;      // 0 when sigma is 0 (no bound).
  int fit_trials = 0;  // --fit: images fitted (the first ones of the setting).
  int fit_converged = 0;
  double fit_rmse_px = NAN;
  int refined_ok = 0;  // BlobFitter accepted its fit (else the centroid is kept).
  double refined_rmse_px = NAN;
  double refined_us = 0;  // Mean time of one FitOne.
};

// Maximum-likelihood reference (--fit): Gauss-Newton least squares of the image model itself,
// theta = (x0, y0, A, b), with r and s known, started at our centroid and the nominal A, b.
// For Gaussian noise this is the ML estimator, which attains the bound asymptotically; it shows
// how much of the gap between the centroid and the bound a model fit can close. Deliberately
// simple and slow (the full pixel integral per iteration); not a detector.
class ModelFitter {
 public:
  explicit ModelFitter(const DiscProfile& profile) : profile_(profile) {}

  // observed: grey levels, row-major size x size. Returns false if it did not converge.
  bool Fit(const std::vector<double>& observed, int size, double start_x, double start_y, double* x,
           double* y) {
    Eigen::Vector4d theta(start_x, start_y, kAmplitude, kBackground);
    constexpr int kMaxIterations = 10;
    constexpr double kStep = 1.0 / kSubsamples;
    const double reach = profile_.extent_px() + 1.0;
    for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
      Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
      Eigen::Vector4d gradient = Eigen::Vector4d::Zero();
      for (int py = 0; py < size; ++py) {
        for (int px = 0; px < size; ++px) {
          double p = 0, gx = 0, gy = 0;
          if (std::abs(px - theta[0]) < reach && std::abs(py - theta[1]) < reach) {
            for (int j = 0; j < kSubsamples; ++j) {
              const double dy = py - 0.5 + (j + 0.5) * kStep - theta[1];
              for (int i = 0; i < kSubsamples; ++i) {
                const double dx = px - 0.5 + (i + 0.5) * kStep - theta[0];
                const double d = std::sqrt(dx * dx + dy * dy);
                p += profile_(d);
                if (d > 1e-12) {
                  // d(d)/d(x0) = -dx / d.
                  const double slope = profile_.Slope(d) / d;
                  gx -= slope * dx;
                  gy -= slope * dy;
                }
              }
            }
            constexpr double kNorm = 1.0 / (kSubsamples * kSubsamples);
            p *= kNorm;
            gx *= kNorm;
            gy *= kNorm;
          }
          const Eigen::Vector4d jacobian(theta[2] * gx, theta[2] * gy, p, 1.0);
          const double residual =
              observed[static_cast<size_t>(py * size + px)] - (theta[3] + theta[2] * p);
          normal += jacobian * jacobian.transpose();
          gradient += jacobian * residual;
        }
      }
      const Eigen::Vector4d delta = normal.ldlt().solve(gradient);
      if (!delta.allFinite()) return false;
      theta += delta;
      if (std::abs(theta[0] - start_x) > 2 || std::abs(theta[1] - start_y) > 2) return false;
      if (std::abs(delta[0]) < 1e-6 && std::abs(delta[1]) < 1e-6) {
        *x = theta[0];
        *y = theta[1];
        return true;
      }
    }
    return false;
  }

 private:
  const DiscProfile& profile_;
};

// The part of ours' error that the noise adds on top of the noise-free (pixel-sampling and
// quantisation) error of the same offsets: sqrt(rmse^2 - rmse_sigma0^2). An approximate split
// (it ignores the cross term), to tell estimator inefficiency from systematic bias.
double NoisePartPx(double rmse_px, double rmse_noise_free_px) {
  return std::sqrt(std::max(0.0, rmse_px * rmse_px - rmse_noise_free_px * rmse_noise_free_px));
}

// Nearest centroid to the truth within the marker's reach; false when none.
bool NearestError(const std::vector<Centroid>& centroids, double tx, double ty, double reach,
                  double* error_sq) {
  double best = reach * reach;
  bool found = false;
  for (const Centroid& c : centroids) {
    const double e = (c.x_px - tx) * (c.x_px - tx) + (c.y_px - ty) * (c.y_px - ty);
    if (e < best) {
      best = e;
      found = true;
    }
  }
  *error_sq = best;
  return found;
}

// The usual OpenCV way: cv::threshold, cv::connectedComponentsWithStats, then cv::moments of
// the grey levels of each component (raw intensities as weights, not threshold-subtracted).
// Reuses its Mats across calls.
class OpenCvCentroider {
 public:
  void Detect(const cv::Mat& image, double threshold, std::vector<Centroid>* centroids) {
    centroids->clear();
    cv::threshold(image, binary_, threshold, 255, cv::THRESH_BINARY);
    if (binary_.depth() != CV_8U) binary_.convertTo(binary8_, CV_8U);
    const cv::Mat& mask = binary_.depth() == CV_8U ? binary_ : binary8_;
    const int n = cv::connectedComponentsWithStats(mask, labels_, stats_, geometric_, 8, CV_32S);
    for (int label = 1; label < n; ++label) {
      const cv::Rect box(
          stats_.at<int>(label, cv::CC_STAT_LEFT), stats_.at<int>(label, cv::CC_STAT_TOP),
          stats_.at<int>(label, cv::CC_STAT_WIDTH), stats_.at<int>(label, cv::CC_STAT_HEIGHT));
      weights_.create(box.size(), CV_64F);
      weights_.setTo(0.0);
      image(box).convertTo(grey_, CV_64F);
      grey_.copyTo(weights_, labels_(box) == label);
      const cv::Moments m = cv::moments(weights_, false);
      if (m.m00 <= 0) continue;
      Centroid c;
      c.x_px = box.x + m.m10 / m.m00;
      c.y_px = box.y + m.m01 / m.m00;
      c.area_px = static_cast<float>(stats_.at<int>(label, cv::CC_STAT_AREA));
      centroids->push_back(c);
    }
  }

 private:
  cv::Mat binary_, binary8_, labels_, stats_, geometric_, weights_, grey_;
};

struct Config {
  int trials = 1000;
  bool mono16 = false;
  std::vector<double> radii_px = {1.5, 2, 3, 4, 6, 8, 12};
  std::vector<double> blurs_px = {0.5, 1.0};
  std::vector<double> sigmas = {0, 1, 2, 4, 8};
  int fit_trials = 0;        // --fit N: also fit the image model to the first N images per setting.
  int occluded_trials = 0;   // --occluded N: partly occluded markers, N per radius.
  int pair_trials = 0;       // --pairs N: touching pairs, N per radius.
  bool sweeps_only = false;  // --sweeps-only: skip the main table.
  std::string csv_path;
};

// All noise levels of one (radius, blur) pair share the rendered mean images (the offsets are
// common random numbers across sigma), which is where the time goes.
std::vector<Row> RunRadiusBlur(const Config& config, double radius_px, double blur_px,
                               uint64_t seed) {
  const DiscProfile profile(radius_px, blur_px);
  // Independent check of the tabulated profile: at the disc centre the blurred disc has the
  // closed form 1 - exp(-r^2 / (2 s^2)) (the Rayleigh distribution function).
  const double centre_closed_form =
      1.0 - std::exp(-radius_px * radius_px / (2 * blur_px * blur_px));
  if (std::abs(profile(0.0) - centre_closed_form) > 1e-6) {
    std::fprintf(stderr,
                 "detect_accuracy: disc profile r %.2f s %.2f is %.9f at the centre, "
                 "expected %.9f\n",
                 radius_px, blur_px, profile(0.0), centre_closed_form);
    return {};
  }
  const int half = static_cast<int>(std::ceil(profile.extent_px())) + 4;
  const int size = 2 * half + 1;
  const double centre = half;
  const double crlb_unit_sq = PositionCrlbAtUnitSigma(profile, size, centre);

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> offset(-0.5, 0.5);
  std::vector<std::vector<double>> means(static_cast<size_t>(config.trials));
  std::vector<double> truth_x, truth_y;
  for (int t = 0; t < config.trials; ++t) {
    truth_x.push_back(centre + offset(rng));
    truth_y.push_back(centre + offset(rng));
    RenderMean(profile, truth_x.back(), truth_y.back(), kAmplitude, kBackground, size, size,
               &means[static_cast<size_t>(t)]);
  }

  // Levels are stored in units of 1/scale grey level: 1 for Mono8, 256 for the Mono16 mode.
  const double scale = config.mono16 ? 256.0 : 1.0;
  const double full_scale = config.mono16 ? 65535.0 : 255.0;
  const int bytes_per_pixel = config.mono16 ? 2 : 1;
  std::vector<uint8_t> pixels(static_cast<size_t>(size * size * bytes_per_pixel));
  cv::Mat mat(size, size, config.mono16 ? CV_16U : CV_8U, pixels.data());
  const ImageView view{pixels.data(), size, size, size * bytes_per_pixel,
                       config.mono16 ? PixelFormat::kMono16 : PixelFormat::kMono8};
  std::vector<Centroid> ours, opencv;
  OpenCvCentroider opencv_centroider;
  const double reach = radius_px + 2.0;
  ModelFitter fitter(profile);
  BlobFitter refiner{BlobFitOptions{}};
  std::vector<double> observed(static_cast<size_t>(size) * static_cast<size_t>(size));

  std::vector<Row> rows;
  for (double sigma : config.sigmas) {
    // Sensible threshold: well above the noise, well below the peak.
    const int threshold = static_cast<int>(
        std::lround(kBackground + (sigma > 0 ? std::max(5.0, 4.0 * sigma) : 20.0)));
    DetectorOptions options;
    options.threshold = threshold;
    options.mono16_bits = 16;
    options.min_area_px = 1;    // Small faint markers must not be dropped from the statistics.
    options.min_roundness = 0;  // Accuracy, not filtering, is measured here.
    MarkerDetector detector(options);
    std::normal_distribution<double> noise(0.0, sigma);
    Row row{{radius_px, blur_px, sigma}, threshold, config.trials, 0, 0, 0, 0, 0};
    double ours_sq = 0, opencv_sq = 0, fit_sq = 0, refined_sq = 0, refined_seconds = 0;
    row.fit_trials = std::min(config.fit_trials, config.trials);
    for (int t = 0; t < config.trials; ++t) {
      const std::vector<double>& mean = means[static_cast<size_t>(t)];
      for (size_t i = 0; i < mean.size(); ++i) {
        const double level = (mean[i] + (sigma > 0 ? noise(rng) : 0.0)) * scale;
        const double q = std::clamp(std::round(level), 0.0, full_scale);
        if (config.mono16) {
          const uint16_t v = static_cast<uint16_t>(q);
          pixels[2 * i] = static_cast<uint8_t>(v & 0xff);
          pixels[2 * i + 1] = static_cast<uint8_t>(v >> 8);
        } else {
          pixels[i] = static_cast<uint8_t>(q);
        }
      }
      detector.Detect(view, &ours);
      opencv_centroider.Detect(mat, threshold * scale, &opencv);
      double e = 0;
      const double tx = truth_x[static_cast<size_t>(t)];
      const double ty = truth_y[static_cast<size_t>(t)];
      const Centroid* nearest = nullptr;
      if (NearestError(ours, tx, ty, reach, &e)) {
        ++row.ours_found;
        ours_sq += e;
        for (const Centroid& c : ours) {
          if ((c.x_px - tx) * (c.x_px - tx) + (c.y_px - ty) * (c.y_px - ty) == e) nearest = &c;
        }
      }
      if (nearest != nullptr) {
        // What the detector can do: refine its centroid with r, s, A, b unknown; keep the
        // centroid when the fit is not accepted.
        const auto start = std::chrono::steady_clock::now();
        const BlobFitResult fit = refiner.FitOne(view, 16, nearest->x_px, nearest->y_px,
                                                 std::sqrt(nearest->area_px / std::numbers::pi));
        refined_seconds +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const double rx = fit.ok ? fit.x_px : nearest->x_px;
        const double ry = fit.ok ? fit.y_px : nearest->y_px;
        row.refined_ok += fit.ok ? 1 : 0;
        refined_sq += (rx - tx) * (rx - tx) + (ry - ty) * (ry - ty);
      }
      if (t < row.fit_trials) {
        // Start from the detector's centroid nearest the truth (the pixel centre if none).
        double start_x = centre, start_y = centre, best = reach * reach;
        for (const Centroid& c : ours) {
          const double d2 = (c.x_px - tx) * (c.x_px - tx) + (c.y_px - ty) * (c.y_px - ty);
          if (d2 < best) {
            best = d2;
            start_x = c.x_px;
            start_y = c.y_px;
          }
        }
        for (size_t i = 0; i < observed.size(); ++i) {
          const int v = config.mono16 ? (pixels[2 * i] | (pixels[2 * i + 1] << 8)) : pixels[i];
          observed[i] = v / scale;
        }
        double fx = 0, fy = 0;
        if (fitter.Fit(observed, size, start_x, start_y, &fx, &fy)) {
          ++row.fit_converged;
          fit_sq += (fx - tx) * (fx - tx) + (fy - ty) * (fy - ty);
        }
      }
      if (NearestError(opencv, truth_x[static_cast<size_t>(t)], truth_y[static_cast<size_t>(t)],
                       reach, &e)) {
        ++row.opencv_found;
        opencv_sq += e;
      }
    }
    row.ours_rmse_px = row.ours_found > 0 ? std::sqrt(ours_sq / row.ours_found) : NAN;
    row.opencv_rmse_px = row.opencv_found > 0 ? std::sqrt(opencv_sq / row.opencv_found) : NAN;
    row.crlb_px = sigma * std::sqrt(crlb_unit_sq);
    if (row.fit_converged > 0) row.fit_rmse_px = std::sqrt(fit_sq / row.fit_converged);
    if (row.ours_found > 0) {
      row.refined_rmse_px = std::sqrt(refined_sq / row.ours_found);
      row.refined_us = 1e6 * refined_seconds / row.ours_found;
    }
    rows.push_back(row);
  }
  return rows;
}

// Goal 1: ours within 1.3x of the bound (needs a bound, so sigma > 0).
const char* RatioGoal(const Row& row) {
  if (row.crlb_px <= 0) return "-";
  return row.ours_rmse_px <= 1.3 * row.crlb_px ? "yes" : "no";
}
// Goal 2: <= 0.03 px at radius >= 3 px with sigma = 2.
const char* AbsoluteGoal(const Row& row) {
  if (row.setting.radius_px < 3 || row.setting.noise_sigma != 2) return "-";
  return row.ours_rmse_px <= 0.03 ? "yes" : "no";
}

// Scenes for the occluded and pair sweeps, rendered in 2D (the radial profile cannot hold an
// occluder or a second disc): the sharp scene sampled on a grid kSceneSuper times finer than
// the pixels (each sample the mean of 4 x 4 point tests), blurred with cv::GaussianBlur and
// averaged back into pixels (cv::resize, INTER_AREA), i.e. the pixel integral of the blurred
// scene. Overlapping discs show their union (the nearer marker hides the farther one); the
// occluder, a half-plane n . p > offset, hides the marker and shows the background level.
constexpr int kSceneSuper = 8;
struct SceneDisc {
  double x, y, r;
};
cv::Mat RenderScene(int size, const std::vector<SceneDisc>& discs, double blur_px, double nx,
                    double ny, double offset) {
  cv::Mat fine(size * kSceneSuper, size * kSceneSuper, CV_64F);
  for (int yy = 0; yy < fine.rows; ++yy) {
    for (int xx = 0; xx < fine.cols; ++xx) {
      double coverage = 0.0;
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
          const double x = (xx + (i + 0.5) / 4.0) / kSceneSuper - 0.5;
          const double y = (yy + (j + 0.5) / 4.0) / kSceneSuper - 0.5;
          if (nx * x + ny * y > offset) continue;
          for (const SceneDisc& d : discs) {
            if ((x - d.x) * (x - d.x) + (y - d.y) * (y - d.y) < d.r * d.r) {
              coverage += 1.0 / 16;
              break;
            }
          }
        }
      }
      fine.at<double>(yy, xx) = kBackground + kAmplitude * coverage;
    }
  }
  cv::Mat blurred, out;
  const double sigma = blur_px * kSceneSuper;
  const int ksize = 2 * static_cast<int>(std::ceil(4 * sigma)) + 1;
  cv::GaussianBlur(fine, blurred, cv::Size(ksize, ksize), sigma, sigma, cv::BORDER_REPLICATE);
  cv::resize(blurred, out, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  return out;
}

// Noise and Mono8 quantisation of a rendered mean.
void QuantiseScene(const cv::Mat& mean, double sigma, std::mt19937_64* rng,
                   std::vector<uint8_t>* pixels) {
  std::normal_distribution<double> noise(0.0, sigma);
  pixels->resize(static_cast<size_t>(mean.rows * mean.cols));
  for (int y = 0; y < mean.rows; ++y) {
    for (int x = 0; x < mean.cols; ++x) {
      const double level = mean.at<double>(y, x) + noise(*rng);
      (*pixels)[static_cast<size_t>(y * mean.cols + x)] =
          static_cast<uint8_t>(std::clamp(std::round(level), 0.0, 255.0));
    }
  }
}

constexpr double kSweepBlurPx = 1.0;
constexpr double kSweepSigma = 2.0;
constexpr int kSweepThreshold = 18;  // b + 4 sigma, as in the main sweep.

// Partly occluded markers: a straight occluder edge cuts a fraction f ~ U(0.1, 0.4) of the
// disc at a random angle; RMSE (to the true disc centre) of our centroid and of the refined
// centre. The chord distance h solves (theta - sin theta) / (2 pi) = f, theta = 2 acos(h / r).
void RunOccludedSweep(const Config& config) {
  std::printf(
      "\nPartly occluded markers (occluder edge cutting 10-40 %% of the disc, random "
      "angle), blur %.1f, sigma %.0f, threshold %d, %d per radius\n",
      kSweepBlurPx, kSweepSigma, kSweepThreshold, config.occluded_trials);
  std::printf("%6s %7s %9s %9s %6s %9s %6s\n", "r_px", "found%", "ours_px", "ref_px", "ref%",
              "ref_p95", "ref_us");
  std::mt19937_64 rng(kSeed + 101);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  BlobFitter refiner{BlobFitOptions{}};
  for (double r : {3.0, 6.0, 12.0}) {
    const int size = static_cast<int>(2 * r) + 16;
    DetectorOptions options;
    options.threshold = kSweepThreshold;
    options.min_area_px = 1;
    options.min_roundness = 0;
    MarkerDetector detector(options);
    std::vector<uint8_t> pixels;
    std::vector<Centroid> found;
    std::vector<double> refined_errors;
    double ours_sq = 0, refined_sq = 0, seconds = 0;
    int n_found = 0, n_ok = 0;
    for (int t = 0; t < config.occluded_trials; ++t) {
      const double cx = size / 2 + unit(rng) - 0.5, cy = size / 2 + unit(rng) - 0.5;
      const double fraction = 0.1 + 0.3 * unit(rng);
      double lo = 0, hi = r;
      for (int i = 0; i < 50; ++i) {
        const double h = 0.5 * (lo + hi);
        const double theta = 2 * std::acos(h / r);
        ((theta - std::sin(theta)) / (2 * std::numbers::pi) > fraction ? lo : hi) = h;
      }
      const double angle = 2 * std::numbers::pi * unit(rng);
      const double nx = std::cos(angle), ny = std::sin(angle);
      const cv::Mat mean = RenderScene(size, {{cx, cy, r}}, kSweepBlurPx, nx, ny,
                                       nx * cx + ny * cy + 0.5 * (lo + hi));
      QuantiseScene(mean, kSweepSigma, &rng, &pixels);
      const ImageView view{pixels.data(), size, size, size, PixelFormat::kMono8};
      detector.Detect(view, &found);
      double e = 0;
      if (!NearestError(found, cx, cy, r + 2, &e)) continue;
      const Centroid* c = nullptr;
      for (const Centroid& k : found) {
        if ((k.x_px - cx) * (k.x_px - cx) + (k.y_px - cy) * (k.y_px - cy) == e) c = &k;
      }
      ++n_found;
      ours_sq += e;
      const auto start = std::chrono::steady_clock::now();
      const BlobFitResult fit =
          refiner.FitOne(view, 8, c->x_px, c->y_px, std::sqrt(c->area_px / std::numbers::pi));
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      n_ok += fit.ok ? 1 : 0;
      const double rx = fit.ok ? fit.x_px : c->x_px, ry = fit.ok ? fit.y_px : c->y_px;
      const double re = (rx - cx) * (rx - cx) + (ry - cy) * (ry - cy);
      refined_sq += re;
      refined_errors.push_back(std::sqrt(re));
    }
    std::sort(refined_errors.begin(), refined_errors.end());
    const double p95 =
        refined_errors.empty() ? NAN : refined_errors[refined_errors.size() * 95 / 100];
    std::printf("%6.1f %7.1f %9.4f %9.4f %6.1f %9.4f %6.1f\n", r,
                100.0 * n_found / config.occluded_trials, std::sqrt(ours_sq / std::max(1, n_found)),
                std::sqrt(refined_sq / std::max(1, n_found)), 100.0 * n_ok / std::max(1, n_found),
                p95, 1e6 * seconds / std::max(1, n_found));
    std::fflush(stdout);
  }
}

// Touching pairs: two equal discs 1.6-2.5 radii apart (centre to centre) at a random angle. The
// detector with split_merged gives SplitBlobInTwo's two kSplit centres (or two separate blobs
// when they do not touch above the threshold); FitTwo starts from those. Pairs the detector
// leaves as one kMerged blob count under "unsplit" and in neither RMSE.
void RunPairSweep(const Config& config) {
  std::printf(
      "\nTouching pairs (1.6-2.5 radii apart, random angle), blur %.1f, sigma %.0f, "
      "threshold %d, %d per radius\n",
      kSweepBlurPx, kSweepSigma, kSweepThreshold, config.pair_trials);
  std::printf("%6s %8s %9s %9s %6s %9s %6s\n", "r_px", "unsplit%", "split_px", "fit2_px", "fit2%",
              "fit2_p95", "fit_us");
  std::mt19937_64 rng(kSeed + 202);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  BlobFitter refiner{BlobFitOptions{}};
  for (double r : {3.0, 4.0, 6.0, 12.0}) {
    const int size = static_cast<int>(4.5 * r) + 16;
    DetectorOptions options;
    options.threshold = kSweepThreshold;
    options.min_area_px = 1;
    options.min_roundness = 0;
    options.split_merged = true;
    MarkerDetector detector(options);
    std::vector<uint8_t> pixels;
    std::vector<Centroid> found;
    std::vector<double> fit_errors;
    double split_sq = 0, fit_sq = 0, seconds = 0;
    int n_pairs = 0, n_unsplit = 0, n_ok = 0;
    for (int t = 0; t < config.pair_trials; ++t) {
      const double separation = r * (1.6 + 0.9 * unit(rng));
      const double angle = std::numbers::pi * unit(rng);
      const double mx = size / 2 + unit(rng) - 0.5, my = size / 2 + unit(rng) - 0.5;
      const double ux = 0.5 * separation * std::cos(angle), uy = 0.5 * separation * std::sin(angle);
      const SceneDisc truth[2] = {{mx - ux, my - uy, r}, {mx + ux, my + uy, r}};
      const cv::Mat mean = RenderScene(size, {truth[0], truth[1]}, kSweepBlurPx, 0, 0, 1e9);
      QuantiseScene(mean, kSweepSigma, &rng, &pixels);
      const ImageView view{pixels.data(), size, size, size, PixelFormat::kMono8};
      detector.Detect(view, &found);
      // The detector's centre nearest each true centre; the pair must be two distinct ones.
      const Centroid* nearest[2] = {nullptr, nullptr};
      for (int k = 0; k < 2; ++k) {
        double best = r * r;
        for (const Centroid& c : found) {
          const double e = (c.x_px - truth[k].x) * (c.x_px - truth[k].x) +
                           (c.y_px - truth[k].y) * (c.y_px - truth[k].y);
          if (e < best) {
            best = e;
            nearest[k] = &c;
          }
        }
      }
      if (nearest[0] == nullptr || nearest[1] == nullptr || nearest[0] == nearest[1]) {
        ++n_unsplit;
        continue;
      }
      ++n_pairs;
      BlobFitStart start[2];
      for (int k = 0; k < 2; ++k) {
        start[k] = {nearest[k]->x_px, nearest[k]->y_px,
                    std::sqrt(nearest[k]->area_px / std::numbers::pi)};
        split_sq += (start[k].x_px - truth[k].x) * (start[k].x_px - truth[k].x) +
                    (start[k].y_px - truth[k].y) * (start[k].y_px - truth[k].y);
      }
      BlobFitResult out[2];
      const auto begin = std::chrono::steady_clock::now();
      const bool ok = refiner.FitTwo(view, 8, start, out);
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
      n_ok += ok ? 1 : 0;
      for (int k = 0; k < 2; ++k) {
        const double x = ok ? out[k].x_px : start[k].x_px, y = ok ? out[k].y_px : start[k].y_px;
        const double e = (x - truth[k].x) * (x - truth[k].x) + (y - truth[k].y) * (y - truth[k].y);
        fit_sq += e;
        fit_errors.push_back(std::sqrt(e));
      }
    }
    std::sort(fit_errors.begin(), fit_errors.end());
    const double p95 = fit_errors.empty() ? NAN : fit_errors[fit_errors.size() * 95 / 100];
    const int centres = std::max(1, 2 * n_pairs);
    std::printf("%6.1f %8.1f %9.4f %9.4f %6.1f %9.4f %6.1f\n", r,
                100.0 * n_unsplit / config.pair_trials, std::sqrt(split_sq / centres),
                std::sqrt(fit_sq / centres), 100.0 * n_ok / std::max(1, n_pairs), p95,
                1e6 * seconds / std::max(1, n_pairs));
    std::fflush(stdout);
  }
}

void PrintUsage(const char* program) {
  std::fprintf(stderr,
               "usage: %s [--quick] [--trials N] [--mono16] [--fit N] [--occluded N] [--pairs N]\n"
               "          [--sweeps-only] [--csv FILE]\n"
               "  --quick     smaller sweep (radius 2, 4, 8; blur 1; 300 trials)\n"
               "  --trials N  images per setting (default 1000, at least 300 is sensible)\n"
               "  --mono16    quantise to 1/256 grey level (Mono16) instead of Mono8\n"
               "  --fit N     also fit the image model (ML reference) to N images per setting\n"
               "  --occluded N  partly occluded sweep: N markers per radius, centroid vs refined\n"
               "  --pairs N   touching-pair sweep: N pairs per radius, split vs FitTwo\n"
               "  --sweeps-only  run only the occluded / pair sweeps\n"
               "  --csv FILE  also write the table as CSV\n",
               program);
}

}  // namespace

int main(int argc, char** argv) {
  Config config;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--quick") {
      config.trials = 300;
      config.radii_px = {2, 4, 8};
      config.blurs_px = {1.0};
    } else if (arg == "--mono16") {
      config.mono16 = true;
    } else if (arg == "--trials" && i + 1 < argc) {
      config.trials = std::atoi(argv[++i]);
      if (config.trials < 1) {
        std::fprintf(stderr, "detect_accuracy: --trials must be a positive count, got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (arg == "--fit" && i + 1 < argc) {
      config.fit_trials = std::atoi(argv[++i]);
      if (config.fit_trials < 1) {
        std::fprintf(stderr, "detect_accuracy: --fit must be a positive count, got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if ((arg == "--occluded" || arg == "--pairs") && i + 1 < argc) {
      const int n = std::atoi(argv[++i]);
      if (n < 1) {
        std::fprintf(stderr, "detect_accuracy: %s must be a positive count, got '%s'\n",
                     arg.c_str(), argv[i]);
        return 2;
      }
      (arg == "--occluded" ? config.occluded_trials : config.pair_trials) = n;
    } else if (arg == "--sweeps-only") {
      config.sweeps_only = true;
    } else if (arg == "--csv" && i + 1 < argc) {
      config.csv_path = argv[++i];
    } else {
      PrintUsage(argv[0]);
      return arg == "--help" || arg == "-h" ? 0 : 2;
    }
  }

  std::FILE* csv = nullptr;
  if (!config.csv_path.empty()) {
    csv = std::fopen(config.csv_path.c_str(), "w");
    if (csv == nullptr) {
      std::fprintf(stderr, "detect_accuracy: cannot write '%s': %s\n", config.csv_path.c_str(),
                   std::strerror(errno));
      return 1;
    }
    std::fprintf(csv,
                 "radius_px,blur_px,sigma,threshold,trials,ours_found,opencv_found,"
                 "ours_rmse_px,opencv_rmse_px,crlb_px,ours_over_crlb,opencv_over_crlb,"
                 "ours_noise_part_over_crlb,goal_ratio,goal_0p03,fit_trials,fit_converged,"
                 "fit_rmse_px,refined_ok,refined_rmse_px,refined_us\n");
  }

  std::printf("Centroid accuracy: background %.0f, amplitude %.0f, %d images per setting, %s\n",
              kBackground, kAmplitude, config.trials,
              config.mono16 ? "Mono16 (1/256 grey quantisation)" : "Mono8");
  std::printf("%6s %5s %5s %4s %6s %6s %9s %9s %9s %8s %8s %8s %5s %5s", "r_px", "blur", "sigma",
              "thr", "ours%", "cv%", "ours_px", "cv_px", "crlb_px", "ours/cr", "cv/crlb",
              "noise/cr", "1.3x", "0.03");
  std::printf(" %9s %7s %6s %6s", "ref_px", "ref/cr", "ref%", "ref_us");
  if (config.fit_trials > 0) std::printf(" %9s %7s %6s", "fit_px", "fit/cr", "fit%");
  std::printf("\n");
  int with_bound = 0, ours_meets = 0, refined_meets = 0, fit_meets = 0, either_meets = 0;
  uint64_t seed = kSeed;
  if (config.sweeps_only) config.radii_px.clear();
  for (double radius_px : config.radii_px) {
    for (double blur_px : config.blurs_px) {
      const std::vector<Row> rows = RunRadiusBlur(config, radius_px, blur_px, seed++);
      if (rows.empty()) return 1;  // The model failed its self-check (message printed).
      double noise_free_rmse_px = NAN;
      for (const Row& row : rows) {
        if (row.setting.noise_sigma == 0) noise_free_rmse_px = row.ours_rmse_px;
      }
      for (const Row& row : rows) {
        const double found = 100.0 * row.ours_found / row.trials;
        const double cv_found = 100.0 * row.opencv_found / row.trials;
        const bool bound = row.crlb_px > 0;
        const double ratio = bound ? row.ours_rmse_px / row.crlb_px : NAN;
        const double cv_ratio = bound ? row.opencv_rmse_px / row.crlb_px : NAN;
        const double noise_ratio =
            bound ? NoisePartPx(row.ours_rmse_px, noise_free_rmse_px) / row.crlb_px : NAN;
        char crlb_text[32], ratio_text[32], cv_ratio_text[32], noise_text[32];
        std::snprintf(crlb_text, sizeof crlb_text, bound ? "%.5f" : "-", row.crlb_px);
        std::snprintf(ratio_text, sizeof ratio_text, bound ? "%.2f" : "-", ratio);
        std::snprintf(cv_ratio_text, sizeof cv_ratio_text, bound ? "%.2f" : "-", cv_ratio);
        std::snprintf(noise_text, sizeof noise_text,
                      bound && std::isfinite(noise_ratio) ? "%.2f" : "-", noise_ratio);
        std::printf("%6.1f %5.1f %5.0f %4d %6.1f %6.1f %9.5f %9.5f %9s %8s %8s %8s %5s %5s",
                    row.setting.radius_px, row.setting.blur_px, row.setting.noise_sigma,
                    row.threshold, found, cv_found, row.ours_rmse_px, row.opencv_rmse_px, crlb_text,
                    ratio_text, cv_ratio_text, noise_text, RatioGoal(row), AbsoluteGoal(row));
        char refined_ratio_text[32];
        std::snprintf(refined_ratio_text, sizeof refined_ratio_text, bound ? "%.2f" : "-",
                      row.refined_rmse_px / row.crlb_px);
        std::printf(" %9.5f %7s %6.1f %6.1f", row.refined_rmse_px, refined_ratio_text,
                    100.0 * row.refined_ok / std::max(1, row.ours_found), row.refined_us);
        if (bound) {
          ++with_bound;
          const bool ours_ok = row.ours_rmse_px <= 1.3 * row.crlb_px;
          const bool refined_ok = row.refined_rmse_px <= 1.3 * row.crlb_px;
          ours_meets += ours_ok ? 1 : 0;
          refined_meets += refined_ok ? 1 : 0;
          either_meets += ours_ok || refined_ok ? 1 : 0;
          fit_meets += row.fit_rmse_px <= 1.3 * row.crlb_px ? 1 : 0;
        }
        if (config.fit_trials > 0) {
          char fit_ratio_text[32];
          std::snprintf(fit_ratio_text, sizeof fit_ratio_text, bound ? "%.2f" : "-",
                        row.fit_rmse_px / row.crlb_px);
          std::printf(" %9.5f %7s %6.1f", row.fit_rmse_px, fit_ratio_text,
                      100.0 * row.fit_converged / std::max(1, row.fit_trials));
        }
        std::printf("\n");
        if (csv != nullptr) {
          std::fprintf(
              csv,
              "%g,%g,%g,%d,%d,%d,%d,%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%s,%s,%d,%d,%.6f,%d,%.6f,"
              "%.2f\n",
              row.setting.radius_px, row.setting.blur_px, row.setting.noise_sigma, row.threshold,
              row.trials, row.ours_found, row.opencv_found, row.ours_rmse_px, row.opencv_rmse_px,
              row.crlb_px, ratio, cv_ratio, noise_ratio, RatioGoal(row), AbsoluteGoal(row),
              row.fit_trials, row.fit_converged, row.fit_rmse_px, row.refined_ok,
              row.refined_rmse_px, row.refined_us);
        }
        std::fflush(stdout);
      }
    }
  }
  std::printf(
      "RMSE <= 1.3 x bound in settings with a bound (%d): ours %d, refined %d, "
      "ours or refined %d",
      with_bound, ours_meets, refined_meets, either_meets);
  if (config.fit_trials > 0) std::printf(", fit (r, s known) %d", fit_meets);
  std::printf("\n");
  if (config.occluded_trials > 0) RunOccludedSweep(config);
  if (config.pair_trials > 0) RunPairSweep(config);
  if (csv != nullptr && std::fclose(csv) != 0) {
    std::fprintf(stderr, "detect_accuracy: error writing '%s'\n", config.csv_path.c_str());
    return 1;
  }
  return 0;
}
