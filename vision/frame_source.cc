// Frames from image files or a video file (vision/frame_source.h).
#include "vision/frame_source.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <set>

#include "core/error.h"
#include "core/file_util.h"

namespace fs = std::filesystem;

namespace vipcap {

bool IsVideoFileName(const std::string& path) {
  static const std::set<std::string> kExt = {".avi", ".mp4",  ".mov", ".mkv",   ".m4v", ".webm",
                                             ".mpg", ".mpeg", ".wmv", ".mjpeg", ".mjpg"};
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return kExt.count(ext) > 0;
}

struct FrameSource::Impl {
  std::vector<std::string> frame_paths;  // image files (empty for a video)
  std::string video_path;                // the video file (empty for image files)
  int num_frames = 0;

  // Video decoding state: `capture` returns frame `next` on its next read.
  cv::VideoCapture capture;
  int next = 0;
  cv::Mat cached;  // the last frame read (as decoded: BGR, grey or BGRA)
  int cached_index = -1;

  bool OpenVideo(std::string* why) {
    capture.release();
    next = 0;
    try {
      // FFmpeg first (it decodes everything common, frame-exactly); then any other backend.
      if (!capture.open(video_path, cv::CAP_FFMPEG) && !capture.open(video_path, cv::CAP_ANY)) {
        *why = "cannot open the video file (no OpenCV backend decodes it)";
        return false;
      }
    } catch (const cv::Exception& e) {
      *why = StrCat("cannot open the video file: ", e.msg);
      return false;
    }
    return true;
  }

  // Decodes frame f of the video into `cached` (see the header: forward only, reopen to go back).
  bool DecodeVideoFrame(int f, std::string* why) {
    if (f == cached_index) return true;
    if (f < next && !OpenVideo(why)) return false;
    try {
      while (next < f) {
        if (!capture.grab()) {
          *why = StrCat("the video stops decoding at frame ", next);
          return false;
        }
        ++next;
      }
      cv::Mat frame;
      if (!capture.read(frame) || frame.empty()) {
        *why = StrCat("the video stops decoding at frame ", next);
        return false;
      }
      ++next;
      cached = frame;
      cached_index = f;
    } catch (const cv::Exception& e) {
      *why = StrCat("decoding failed: ", e.msg);
      return false;
    }
    return true;
  }

  // Frame f as decoded (8-bit, 1, 3 or 4 channels), or empty with *why set.
  cv::Mat Read(int f, std::string* why) {
    if (f < 0 || f >= num_frames) {
      *why = StrCat("out of range: the source has frames 0 … ", num_frames - 1);
      return {};
    }
    if (!video_path.empty()) return DecodeVideoFrame(f, why) ? cached : cv::Mat();
    cv::Mat image;
    try {
      image = cv::imread(frame_paths[f], cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      *why = StrCat("cannot decode the image: ", e.msg);
      return {};
    }
    if (image.empty()) {
      std::error_code ec;
      *why = fs::exists(frame_paths[f], ec) ? "cannot decode the image" : "no such image file";
      return {};
    }
    if (image.depth() != CV_8U) {  // 16-bit PNG etc.: scale to 8 bits
      cv::Mat eight;
      const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : 1.0;
      image.convertTo(eight, CV_8U, scale);
      image = eight;
    }
    return image;
  }

  bool ReadGray(int f, GrayImage* out, std::string* why) {
    const cv::Mat image = Read(f, why);
    if (image.empty()) return false;
    cv::Mat gray;
    if (image.channels() == 1) {
      gray = image;
    } else if (image.channels() == 3) {
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
    } else {
      *why = StrCat(image.channels(), " channels (need grey, BGR or BGRA)");
      return false;
    }
    out->width = gray.cols;
    out->height = gray.rows;
    out->pixels.resize(static_cast<size_t>(gray.cols) * gray.rows);
    for (int y = 0; y < gray.rows; ++y) {
      std::copy_n(gray.ptr<uint8_t>(y), gray.cols,
                  out->pixels.data() + static_cast<size_t>(y) * gray.cols);
    }
    return true;
  }

  std::string PathOf(int f) const {
    if (!video_path.empty()) return video_path;
    return f >= 0 && f < num_frames ? frame_paths[f] : std::string("<frame source>");
  }
};

FrameSource::FrameSource(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FrameSource::~FrameSource() = default;
FrameSource::FrameSource(FrameSource&&) noexcept = default;
FrameSource& FrameSource::operator=(FrameSource&&) noexcept = default;

FrameSource FrameSource::FromImageFiles(const std::vector<std::string>& frame_paths) {
  VIPCAP_CHECK(!frame_paths.empty(), "FrameSource::FromImageFiles: no frames");
  auto impl = std::make_unique<Impl>();
  impl->frame_paths = frame_paths;
  impl->num_frames = static_cast<int>(frame_paths.size());
  return FrameSource(std::move(impl));
}

FrameSource FrameSource::FromVideoFile(const std::string& path, int num_frames) {
  VIPCAP_CHECK(num_frames == -1 || num_frames >= 1, "FrameSource::FromVideoFile: num_frames ",
               num_frames, " must be ≥ 1 or −1 (all)");
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path, "no such video file");
  auto impl = std::make_unique<Impl>();
  impl->video_path = path;
  std::string why;
  if (!impl->OpenVideo(&why)) throw InputError(path, why);
  // Count the frames by decoding them all (see the header), then start again at frame 0.
  int count = 0;
  try {
    while (impl->capture.grab()) ++count;
  } catch (const cv::Exception& e) {
    throw InputError(path, "decoding failed after ", count, " frames: ", e.msg);
  }
  if (count == 0) throw InputError(path, "the video has no decodable frame");
  if (num_frames > count) {
    throw InputError(path, "the video has ", count, " frames, fewer than the ", num_frames,
                     " asked for (capture.json video.num_frames?)");
  }
  impl->num_frames = num_frames == -1 ? count : num_frames;
  if (!impl->OpenVideo(&why)) throw InputError(path, why);
  return FrameSource(std::move(impl));
}

int FrameSource::num_frames() const { return impl_->num_frames; }
bool FrameSource::is_video_file() const { return !impl_->video_path.empty(); }
std::string FrameSource::FramePath(int frame) const { return impl_->PathOf(frame); }

std::string FrameSource::FrameLabel(int frame) const {
  if (is_video_file()) {
    return StrCat(fs::path(impl_->video_path).filename().string(), "#frame ", frame);
  }
  return fs::path(impl_->PathOf(frame)).filename().string();
}

bool FrameSource::ReadGray(int frame, GrayImage* out, std::string* problem) {
  VIPCAP_CHECK(out != nullptr, "FrameSource::ReadGray: null output");
  std::string why;
  if (impl_->ReadGray(frame, out, &why)) return true;
  if (problem) *problem = StrCat(FramePath(frame), ": frame ", frame, ": ", why);
  return false;
}

GrayImage FrameSource::ReadGrayOrThrow(int frame) {
  GrayImage image;
  std::string why;
  if (!impl_->ReadGray(frame, &image, &why)) {
    throw InputError(FramePath(frame), "frame ", frame, ": ", why);
  }
  return image;
}

std::string FrameSource::ExportedFrameName(int frame) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.png", frame);
  return name;
}

std::vector<std::string> FrameSource::ExportFrames(const std::string& folder) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) throw InputError(folder, "cannot create the folder: ", ec.message());
  std::vector<std::string> paths;
  for (int f = 0; f < num_frames(); ++f) {
    std::string why;
    const cv::Mat image = impl_->Read(f, &why);
    if (image.empty()) throw InputError(FramePath(f), "frame ", f, ": ", why);
    std::vector<uint8_t> png;
    bool encoded = false;
    try {
      encoded = cv::imencode(".png", image, png);
    } catch (const cv::Exception& e) {
      throw InputError(FramePath(f), "frame ", f, ": PNG encoding failed: ", e.msg);
    }
    if (!encoded) throw InputError(FramePath(f), "frame ", f, ": PNG encoding failed");
    paths.push_back((fs::path(folder) / ExportedFrameName(f)).string());
    WriteBytesAtomically(paths.back(), png);
  }
  return paths;
}

}  // namespace vipcap
