// The frames of a video, from numbered image files or from one video file, read as 8-bit grey
// (core/gray_image.h) so that layers above vision/ never touch OpenCV.
//
//  * Image files, one per frame, given as a list of paths (a capture's `video.frames` pattern
//    is expanded by its owner, datasets/formats/capture.h's Capture::VideoFramePath, so the pattern
//    syntax lives in one place). Any format cv::imread decodes.
//  * A video file (`video.file`), decoded with cv::VideoCapture (FFmpeg/GStreamer backends on
//    Debian, or OpenCV's own MJPEG/AVI reader). Decoding is **sequential**: seeking
//    (CAP_PROP_POS_FRAMES) lands on the nearest key frame, or off by a frame or two, depending
//    on the codec, container and backend, so it is never used. Reading frame f after frame g < f
//    decodes (grabs) forward from g; reading a frame before the current position reopens the
//    file and decodes from the start. The last frame read is cached (reading it again is free).
//    Reading frames in increasing order — what every caller does — costs one decode pass.
//    On opening, the whole file is decoded once to count its frames exactly (containers'
//    frame-count fields are unreliable, which is also why capture.json states num_frames).
//
// Errors: a video file that does not open, or one that has fewer frames than asked for, is an
// InputError naming the file (and the count found) when the source is made. A frame that
// cannot be read (missing or undecodable image file, decoding failure) is reported by ReadGray
// (false + a message naming the file and the frame) or thrown as InputError by ReadGrayOrThrow.
//
// Not thread-safe (a video file has one decoding position). Movable, not copyable.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/gray_image.h"

namespace vipcap {

// Video file extensions vipcap recognises as videos where an input may also be an image (the
// calibration inputs): .avi .mp4 .mov .mkv .m4v .webm .mpg .mpeg .wmv .mjpeg .mjpg, any case.
bool IsVideoFileName(const std::string& path);

class FrameSource {
 public:
  // Frame f is the image file frame_paths[f]. No file is touched here. Error if empty.
  static FrameSource FromImageFiles(const std::vector<std::string>& frame_paths);
  // The frames of a video file. num_frames ≥ 1: use the first num_frames frames (InputError
  // naming the file and the count found if the video has fewer); num_frames = −1: all of them.
  // InputError if the file does not exist, does not open or has no frame.
  static FrameSource FromVideoFile(const std::string& path, int num_frames = -1);

  ~FrameSource();
  FrameSource(FrameSource&&) noexcept;
  FrameSource& operator=(FrameSource&&) noexcept;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  int num_frames() const;
  bool is_video_file() const;
  // The file frame f comes from: its image file, or the video file.
  std::string FramePath(int frame) const;
  // A short name for messages: the image's file name ("000012.png"), or the video's file name
  // and the frame ("calib.avi#frame 120").
  std::string FrameLabel(int frame) const;

  // Frame f as grey (colour frames converted with OpenCV's BGR→grey weights). On failure
  // returns false and sets *problem (if given) to one line naming the file and the frame: an
  // out-of-range frame, a missing or undecodable image file, a video that stops decoding.
  bool ReadGray(int frame, GrayImage* out, std::string* problem = nullptr);
  // The same, throwing InputError(FramePath(frame), "frame f: ...") on failure.
  GrayImage ReadGrayOrThrow(int frame);

  // Writes every frame as a PNG file folder/ExportedFrameName(f) (colour kept), creating the
  // folder; each file atomically. Returns the paths in frame order. For tools that need image
  // files (COLMAP). InputError naming the frame for a frame that cannot be read, or the
  // folder/file when it cannot be written.
  std::vector<std::string> ExportFrames(const std::string& folder);
  // "000000.png", "000001.png", … (six digits, more from frame 1 000 000 on): sorted by name =
  // sorted by frame.
  static std::string ExportedFrameName(int frame);

 private:
  struct Impl;
  explicit FrameSource(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vipcap
