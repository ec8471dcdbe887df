// SPDX-License-Identifier: Apache-2.0
// The "files" backend: image-sequence folders played through PooledCamera.
#include "acquisition/files_backend.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "acquisition/internal_util.h"
#include "acquisition/pooled_camera.h"

namespace mocap::acquisition {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

bool IsFrameFile(const fs::directory_entry& entry) {
  std::error_code error;
  if (!entry.is_regular_file(error)) return false;
  const std::string extension = Lower(entry.path().extension().string());
  return extension == ".png" || extension == ".pgm";
}

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// Reads one frame as a single-channel image: 8-bit grey as is, 8-bit colour converted to grey,
// 16-bit grey as is. `grey` is scratch for the conversion.
Status ReadGrey(const std::string& path, cv::Mat* image, cv::Mat* grey) {
  *image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image->empty()) return Status::Error("files: " + path + ": cannot read image");
  if (image->type() == CV_8UC3 || image->type() == CV_8UC4) {
    cv::cvtColor(*image, *grey,
                 image->type() == CV_8UC3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    std::swap(*image, *grey);
  } else if (image->type() != CV_8UC1 && image->type() != CV_16UC1) {
    return Status::Error("files: " + path +
                         ": unsupported pixel type (need 8-bit grey, 8-bit colour or 16-bit grey)");
  }
  return Status::Ok();
}

std::vector<std::string> ListFrameFiles(const fs::path& folder, std::string* error) {
  std::vector<std::string> files;
  std::error_code code;
  for (fs::directory_iterator it(folder, code), end; !code && it != end; it.increment(code)) {
    if (IsFrameFile(*it)) files.push_back(it->path().string());
  }
  if (code) {
    *error = "files: " + folder.string() + ": cannot list folder (" + code.message() + ")";
    return {};
  }
  // File-name order: recorders write zero-padded numbers, so plain byte order is frame order.
  std::sort(files.begin(), files.end());
  return files;
}

class FilesCamera : public PooledCamera {
 public:
  FilesCamera(CameraInfo info, std::vector<std::string> files, double fps)
      : PooledCamera(std::move(info)), files_(std::move(files)), fps_(fps) {}
  ~FilesCamera() override { Stop(); }

 protected:
  ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes, Frame* frame,
                             std::string* error) override {
    if (sequence >= static_cast<int64_t>(files_.size())) return ProduceResult::kEndOfStream;
    const std::string& path = files_[static_cast<size_t>(sequence)];
    if (Status status = ReadGrey(path, &image_, &grey_); !status.ok()) {
      *error = status.message();
      return ProduceResult::kError;
    }
    const CameraInfo& camera = info();
    if (image_.cols != camera.width || image_.rows != camera.height) {
      *error = "files: " + path + ": size " + SizeText(image_.cols, image_.rows) +
               " differs from the first frame's " + SizeText(camera.width, camera.height);
      return ProduceResult::kError;
    }
    const bool mono16 = image_.type() == CV_16UC1;
    if (mono16 != (camera.format == PixelFormat::kMono16)) {
      *error = "files: " + path + ": " + (mono16 ? "16" : "8") +
               "-bit pixels differ from the first frame's " + (mono16 ? "8" : "16") + "-bit ones";
      return ProduceResult::kError;
    }
    const size_t row_bytes = static_cast<size_t>(image_.cols) * image_.elemSize();
    for (int y = 0; y < image_.rows; ++y) {
      std::memcpy(pixels + static_cast<ptrdiff_t>(y) * stride_bytes, image_.ptr(y), row_bytes);
    }
    frame->frame_id = sequence;
    frame->device_timestamp_ns = TimestampNs(sequence);
    return ProduceResult::kFrame;
  }

  void PaceBeforeFrame(int64_t sequence) override {
    // Live playback runs at the recording's rate; lossless playback as fast as consumed.
    if (!settings().lossless) PaceToTimestamp(TimestampNs(sequence));
  }

 private:
  TimeNs TimestampNs(int64_t sequence) const {
    return std::llround(static_cast<double>(sequence) * 1e9 / fps_);
  }

  std::vector<std::string> files_;
  double fps_;
  cv::Mat image_;  // Decoded frame; OpenCV reuses nothing across imread() calls.
  cv::Mat grey_;   // Colour-to-grey conversion target, reused.
};

class FilesBackend : public CameraBackend {
 public:
  FilesBackend(fs::path root, std::vector<std::string> cameras, double fps)
      : root_(std::move(root)), cameras_(std::move(cameras)), fps_(fps) {}

  std::string name() const override { return kFilesBackendName; }

  std::vector<CameraInfo> ListCameras() override {
    std::vector<CameraInfo> infos;
    for (const std::string& camera : cameras_) {
      CameraInfo info = BaseInfo(camera);
      // The size comes from the first frame; a folder that cannot be read lists as 0x0 and
      // OpenCamera() says why.
      std::string error;
      const std::vector<std::string> files = ListFrameFiles(root_ / camera, &error);
      cv::Mat image, grey;
      if (!files.empty() && ReadGrey(files.front(), &image, &grey).ok()) {
        info.width = image.cols;
        info.height = image.rows;
        info.format = image.type() == CV_16UC1 ? PixelFormat::kMono16 : PixelFormat::kMono8;
      }
      infos.push_back(std::move(info));
    }
    return infos;
  }

  StatusOr<std::unique_ptr<Camera>> OpenCamera(const std::string& id) override {
    if (std::find(cameras_.begin(), cameras_.end(), id) == cameras_.end()) {
      return Status::Error("files: no camera folder '" + id + "' in '" + root_.string() +
                           "' (known: " + JoinNames(cameras_) + ")");
    }
    const fs::path folder = root_ / id;
    std::string error;
    std::vector<std::string> files = ListFrameFiles(folder, &error);
    if (!error.empty()) return Status::Error(error);
    if (files.empty()) {
      return Status::Error("files: " + folder.string() + ": no PNG or PGM frames");
    }
    cv::Mat image, grey;
    if (Status status = ReadGrey(files.front(), &image, &grey); !status.ok()) return status;
    CameraInfo info = BaseInfo(id);
    info.width = image.cols;
    info.height = image.rows;
    info.format = image.type() == CV_16UC1 ? PixelFormat::kMono16 : PixelFormat::kMono8;
    return std::unique_ptr<Camera>(
        std::make_unique<FilesCamera>(std::move(info), std::move(files), fps_));
  }

 private:
  static CameraInfo BaseInfo(const std::string& camera) {
    CameraInfo info;
    info.id = camera;
    info.name = camera;
    info.model = "image sequence";
    return info;
  }

  fs::path root_;
  std::vector<std::string> cameras_;
  double fps_;
};

}  // namespace

StatusOr<std::unique_ptr<CameraBackend>> CreateFilesBackend(const BackendOptions& options) {
  const std::string root = OptionString(options, "root", "");
  if (root.empty()) {
    return Status::Error(
        "files: option 'root' is required (a folder with one sub-folder of frames per camera)");
  }
  StatusOr<double> fps = OptionDouble(options, "fps", 120.0);
  if (!fps.ok()) return Status::Error("files: " + fps.message());
  if (*fps <= 0) {
    return Status::Error("files: option 'fps' must be positive, got " + options.at("fps"));
  }
  std::error_code code;
  if (!fs::is_directory(root, code)) {
    return Status::Error("files: root '" + root + "' is not a folder");
  }
  std::vector<std::string> cameras;
  for (fs::directory_iterator it(root, code), end; !code && it != end; it.increment(code)) {
    std::error_code entry_code;
    if (it->is_directory(entry_code)) cameras.push_back(it->path().filename().string());
  }
  if (code) {
    return Status::Error("files: root '" + root + "': cannot list folder (" + code.message() + ")");
  }
  if (cameras.empty()) return Status::Error("files: root '" + root + "' has no camera folders");
  std::sort(cameras.begin(), cameras.end());
  return std::unique_ptr<CameraBackend>(
      std::make_unique<FilesBackend>(fs::path(root), std::move(cameras), *fps));
}

}  // namespace mocap::acquisition
