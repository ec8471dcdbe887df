// SPDX-License-Identifier: Apache-2.0
// BlobFitter: refines marker centres by a robust least-squares fit of a blurred-disc image model.
#pragma once

#include <cstdint>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

struct BlobFitOptions {
  // The fit window extends this far (px) beyond the starting radius on every side, so that it
  // holds the blurred edge, some background and an occluded or under-estimated rim.
  int margin_px = 3;
  // Fit the blur of the optics (one more parameter) or keep it at blur_px.
  bool fit_blur = true;
  // Standard deviation (px) of the Gaussian point spread of the optics, excluding the pixel
  // aperture (which the model adds): the fixed value, or the start when fit_blur.
  double blur_px = 0.7;
  // Cauchy loss scale, in units of the noise standard deviation estimated from the residuals
  // (1.4826 x their median absolute value). 3 keeps about 98 % of the least-squares efficiency
  // on Gaussian noise and gives a pixel of an occluder or a neighbour (residual of the order
  // of the marker's amplitude) almost no weight.
  double robust_scale = 3.0;
  // Residuals ABOVE the model (light it lacks: a neighbour's, or a rim the start missed) keep a
  // loss scale of at least this fraction of the starting amplitude. An occluder only ever
  // removes light, and with one symmetric narrow scale a smaller disc inside the visible part
  // of an occluded marker would explain the image better than the true disc (the rim it
  // leaves out is smaller than the hidden part); this asymmetry makes the true disc the
  // minimum, while a neighbour's light (residual ~ amplitude) still gets a weight of ~0.06.
  double bright_scale = 0.25;
  // Floor of that noise estimate, in grey levels on the Mono8 scale (quantisation alone is
  // 0.29): a noise-free image must not make the loss infinitely narrow.
  double min_noise = 0.5;
  // Evaluations of the model over the window (each one pass over its pixels).
  int max_iterations = 15;
  // Plausibility of the result (else ok = false and the caller keeps its centroid): the centre
  // moved at most max_shift_px plus half the starting radius from the start ...
  double max_shift_px = 1.5;
  // ... the radius is at least min_radius_px (a hot pixel is not a marker) and within
  // [1 / max_radius_ratio, max_radius_ratio] of the start ...
  double min_radius_px = 1.0;
  double max_radius_ratio = 2.0;
  // ... the amplitude is at least min_contrast noise standard deviations ...
  double min_contrast = 5.0;
  // ... and the covariance-based position uncertainty is at most this.
  double max_sigma_xy_px = 0.5;
  // Largest window side (px): bounds the cost and the scratch of one fit (a start radius that
  // needs more gives ok = false).
  int max_window_px = 96;
  // Pair model: where two discs overlap, the nearer marker hides the farther one (a real
  // image: I = b + A1 D1 + A2 D2 - sqrt(A1 A2) D1 D2), or their light adds (a renderer that
  // sums discs, such as firmware_sim's).
  bool overlap_adds = false;

  Status Check() const;
};

// Why a fit stopped.
enum class BlobFitTermination : uint8_t {
  kConverged = 0,      // Steps below tolerance with the loss at its final scale.
  kMaxIterations = 1,  // Out of iterations (the result may still be plausible).
  kBadInput = 2,       // Malformed image, start outside the image, window too small or large.
  kDiverged = 3,       // Singular normal equations or non-finite parameters.
};

// One fitted disc. Coordinates are full-image pixels, origin at the centre of the top-left
// pixel; levels are grey levels on the Mono8 scale (Mono16 levels divided by 2^(bits - 8)).
struct BlobFitResult {
  // True when the fit converged (or ran out of iterations near a minimum) and passed the
  // plausibility tests of BlobFitOptions; otherwise keep the starting centroid.
  bool ok = false;
  BlobFitTermination termination = BlobFitTermination::kBadInput;
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;
  double amplitude = 0.0;   // Level of the disc above the background.
  double background = 0.0;  // Shared by both discs of a pair.
  double blur_px = 0.0;     // Optical PSF standard deviation (shared by a pair).
  // sqrt(var x + var y) from the covariance (J^T W J)^-1 scaled by the residual variance: the
  // expected position error when the model holds.
  double sigma_xy_px = 0.0;
  double rms = 0.0;    // Residual RMS over the window, in grey levels (all pixels).
  double noise = 0.0;  // Robust noise estimate that scaled the loss (grey levels).
  int iterations = 0;
  bool clipped = false;  // The window was cut by the image border.
};

// Where a fit starts: a detected centre and a radius estimate (e.g. sqrt(area / pi)).
struct BlobFitStart {
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;
};

// Fits I(p) = b + sum_k A_k D(|p - c_k|; r_k, s) to the pixels of a window around one blob or
// a touching pair, where D is a uniform disc of radius r convolved with a Gaussian of standard
// deviation s and integrated over the pixel. Free: centre(s), radius (radii), amplitude(s),
// background and (with fit_blur) s.
//
// D is 1 - Q1(d / s_e, r / s_e) (Marcum's Q function: the probability that a 2D Gaussian at
// distance d from the disc centre falls inside it), with s_e^2 = s^2 + 1/12: the pixel
// aperture is folded into the blur by its variance (exact to second order in every direction,
// since a unit square projects onto any line with variance 1/12). D is read from a table over
// t = (d - r) / s_e and kappa = s_e / r built once per process from the exact integral; see
// docs/detection.md for the error of both approximations.
//
// Solver: Levenberg-Marquardt (Marquardt 1963) with diagonal scaling on Eigen fixed-size normal
// equations (6 or 10 parameters) and a Cauchy loss by iteratively reweighted least squares.
// The loss scale starts at half the amplitude and halves every iteration down to robust_scale
// times the noise estimate (graduated non-convexity, Blake & Zisserman 1987), so the start,
// biased by an occluder, is first pulled by all pixels and only then stops listening to those
// the model cannot explain. Not a Ceres problem: this runs per marker per frame on a
// few-hundred-pixel window, where building a problem, its residual blocks and its solver
// state would cost more than the fit and allocate every time.
//
// One instance per thread (not thread-safe); its scratch is reused, so after the first fits
// of the largest window FitOne / FitTwo do not allocate.
class BlobFitter {
 public:
  explicit BlobFitter(BlobFitOptions options);

  const BlobFitOptions& options() const { return options_; }

  // Fits one disc started at (x0_px, y0_px) with radius r0_px. mono16_bits: significant bits
  // of Mono16 images (8..16; ignored for Mono8).
  BlobFitResult FitOne(const ImageView& image, int mono16_bits, double x0_px, double y0_px,
                       double r0_px);
  BlobFitResult FitOne(const ImageView& image, int mono16_bits, const BlobFitStart& start) {
    return FitOne(image, mono16_bits, start.x_px, start.y_px, start.radius_px);
  }

  // Fits two touching discs (e.g. the two parts of a merged blob from SplitBlobInTwo) jointly
  // on the window that holds both. Fills out[0], out[1] in the order of start; returns true
  // when both are ok.
  bool FitTwo(const ImageView& image, int mono16_bits, const BlobFitStart start[2],
              BlobFitResult out[2]);

 private:
  // Grey levels (Mono8 scale) of the current window, row-major, and per-pixel residuals.
  struct Window {
    int x0 = 0, y0 = 0, width = 0, height = 0;
    bool clipped = false;
    std::vector<float> level;
    std::vector<float> residual;
    std::vector<float> trial;    // Residuals of the step being tried.
    std::vector<float> scratch;  // |residual| for the median.
  };

  // Copies the pixels of [x_lo, x_hi] x [y_lo, y_hi] (clipped to the image) into window_.
  bool LoadWindow(const ImageView& image, int mono16_bits, double x_lo, double x_hi, double y_lo,
                  double y_hi);

  // Plausibility tests of BlobFitOptions on one fitted disc started at `start`.
  bool Plausible(const BlobFitResult& fit, const BlobFitStart& start) const;

  BlobFitOptions options_;
  Window window_;
};

namespace blob_fit_internal {
// The blurred-disc profile D as the fitter evaluates it (the table), for d, r, s_e in px, where
// s_e is the total blur (optics and pixel). For tests and the accuracy study.
double TabulatedDiscProfile(double d_px, double radius_px, double total_blur_px);
// The same profile from the exact 1D integral (slow).
double ExactDiscProfile(double d_px, double radius_px, double total_blur_px);
}  // namespace blob_fit_internal

}  // namespace mocap::acquisition
