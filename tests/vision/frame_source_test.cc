// FrameSource: a small MJPG/AVI video written with cv::VideoWriter and frame PNGs read back —
// frame count, content (MJPG is lossy: compared with a tolerance, and each frame must be
// nearest to the frame written at its index, which catches off-by-one decoding), random order,
// export, and the errors that name the file.
#include "vision/frame_source.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/error.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::InputErrorOf;
using testing::TempDir;

constexpr int kWidth = 160, kHeight = 120;

// Frame k: a smooth colour gradient and a bright 24×24 square whose position depends on k, so
// neighbouring frames differ by far more than MJPG's compression error.
cv::Mat SyntheticFrame(int k) {
  cv::Mat img(kHeight, kWidth, CV_8UC3);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(40 + x / 2),
                                          static_cast<uint8_t>(60 + y / 2), 90);
    }
  }
  cv::rectangle(img, cv::Rect(8 + 11 * k, 30 + 5 * (k % 3), 24, 24), cv::Scalar(240, 240, 240),
                cv::FILLED);
  return img;
}

cv::Mat Gray(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

double MeanAbsDiff(const GrayImage& a, const cv::Mat& b) {
  const cv::Mat view(a.height, a.width, CV_8UC1, const_cast<uint8_t*>(a.pixels.data()));
  return cv::mean(cv::abs(cv::Mat_<double>(view) - cv::Mat_<double>(b)))[0];
}

std::string WriteVideo(const std::string& path, int n) {
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                         cv::Size(kWidth, kHeight), true);
  EXPECT_TRUE(writer.isOpened()) << "OpenCV cannot write MJPG/AVI here";
  for (int k = 0; k < n; ++k) writer.write(SyntheticFrame(k));
  writer.release();
  return path;
}

TEST(FrameSourceTest, ReadsAVideoFileBackFrameByFrame) {
  TempDir tmp;
  const std::string video = WriteVideo(tmp.File("clip.avi"), 10);
  FrameSource source = FrameSource::FromVideoFile(video);
  EXPECT_TRUE(source.is_video_file());
  ASSERT_EQ(source.num_frames(), 10);  // counted by decoding
  EXPECT_EQ(source.FramePath(3), video);
  EXPECT_EQ(source.FrameLabel(3), "clip.avi#frame 3");

  // In order, then backwards (reopens) and skipping (grabs forward): always the right frame.
  for (int k : {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 7, 2, 2, 9, 0}) {
    GrayImage g;
    std::string problem;
    ASSERT_TRUE(source.ReadGray(k, &g, &problem)) << problem;
    ASSERT_EQ(g.width, kWidth);
    ASSERT_EQ(g.height, kHeight);
    ASSERT_EQ(g.pixels.size(), static_cast<size_t>(kWidth * kHeight));
    // MJPG at OpenCV's default quality (95) on this smooth picture: a few grey levels at most.
    const double own = MeanAbsDiff(g, Gray(SyntheticFrame(k)));
    EXPECT_LT(own, 3.0) << "frame " << k;
    // Neighbours differ by a moved 24×24 square (~10 grey levels on average over the image).
    for (int other : {k - 1, k + 1}) {
      if (other < 0 || other > 9) continue;
      EXPECT_GT(MeanAbsDiff(g, Gray(SyntheticFrame(other))), own + 3.0)
          << "frame " << k << " looks like frame " << other;
    }
  }

  // The first 4 frames only (capture.json says 4 of a longer video): fine.
  EXPECT_EQ(FrameSource::FromVideoFile(video, 4).num_frames(), 4);
}

TEST(FrameSourceTest, VideoErrorsNameTheFile) {
  TempDir tmp;
  const std::string video = WriteVideo(tmp.File("clip.avi"), 6);
  // More frames asked for than the video has: the file and the count found.
  ExpectContains(InputErrorOf([&] { FrameSource::FromVideoFile(video, 20); }),
                 {"clip.avi", "has 6 frames", "20"});
  // A missing file; a file that is no video.
  ExpectContains(InputErrorOf([&] { FrameSource::FromVideoFile(tmp.File("nope.avi")); }),
                 {"nope.avi", "no such video file"});
  testing::WriteFileBytes(tmp.File("junk.avi"), "RIFF\x04\0\0\0AVI not really a video");
  ExpectContains(InputErrorOf([&] { FrameSource::FromVideoFile(tmp.File("junk.avi")); }),
                 {"junk.avi"});

  // Out of range: false with a message naming the file and frame; the throwing variant too.
  FrameSource source = FrameSource::FromVideoFile(video);
  GrayImage g;
  std::string problem;
  EXPECT_FALSE(source.ReadGray(6, &g, &problem));
  ExpectContains(problem, {"clip.avi", "frame 6", "out of range", "0 … 5"});
  EXPECT_FALSE(source.ReadGray(-1, &g, &problem));
  ExpectContains(InputErrorOf([&] { source.ReadGrayOrThrow(6); }), {"clip.avi", "frame 6"});
  // The source still works after an error.
  EXPECT_TRUE(source.ReadGray(5, &g, &problem)) << problem;
}

TEST(FrameSourceTest, ImageFilesAndExport) {
  TempDir tmp;
  std::vector<std::string> paths;
  for (int k = 0; k < 3; ++k) {
    paths.push_back(tmp.File("f" + std::to_string(k) + ".png"));
    cv::imwrite(paths.back(), SyntheticFrame(k));
  }
  paths.push_back(tmp.File("missing.png"));
  FrameSource source = FrameSource::FromImageFiles(paths);
  EXPECT_FALSE(source.is_video_file());
  EXPECT_EQ(source.num_frames(), 4);
  EXPECT_EQ(source.FrameLabel(1), "f1.png");
  GrayImage g;
  std::string problem;
  ASSERT_TRUE(source.ReadGray(2, &g, &problem)) << problem;
  EXPECT_EQ(MeanAbsDiff(g, Gray(SyntheticFrame(2))), 0.0);  // PNG: lossless, same conversion
  EXPECT_FALSE(source.ReadGray(3, &g, &problem));
  ExpectContains(problem, {"missing.png", "frame 3", "no such image file"});
  ExpectContains(InputErrorOf([&] { source.ReadGrayOrThrow(3); }), {"missing.png", "frame 3"});
  testing::WriteFileBytes(paths[1], "\x89PNG\r\n\x1a\n truncated");
  ExpectContains(InputErrorOf([&] { source.ReadGrayOrThrow(1); }),
                 {"f1.png", "frame 1", "cannot decode"});

  // Export of a video: one PNG per frame, named by frame, the decoded colour frame.
  const std::string video = WriteVideo(tmp.File("clip.avi"), 5);
  FrameSource clip = FrameSource::FromVideoFile(video);
  const std::vector<std::string> exported = clip.ExportFrames(tmp.File("out/images"));
  ASSERT_EQ(exported.size(), 5u);
  EXPECT_EQ(fs::path(exported[4]).filename(), "000004.png");
  EXPECT_EQ(FrameSource::ExportedFrameName(12), "000012.png");
  const cv::Mat png = cv::imread(exported[3], cv::IMREAD_COLOR);
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.size(), cv::Size(kWidth, kHeight));
  ASSERT_TRUE(clip.ReadGray(3, &g, &problem)) << problem;
  EXPECT_LT(MeanAbsDiff(g, Gray(png)), 0.5);  // the same decoded frame (grey rounding only)
  // The export failing on an unreadable frame names it.
  ExpectContains(InputErrorOf([&] { source.ExportFrames(tmp.File("out2")); }), {"f1.png", "frame 1"});
}

}  // namespace
}  // namespace vipcap
