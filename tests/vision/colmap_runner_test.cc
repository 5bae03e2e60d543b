#include "vision/colmap_runner.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::ReadFileBytes;
using testing::TempDir;
using testing::WriteFileBytes;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no Error thrown>";
}

// Sets an environment variable for the scope, restoring it afterwards.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) old_ = old;
    setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (had_) {
      setenv(name_, old_.c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }

 private:
  const char* name_;
  bool had_ = false;
  std::string old_;
};

// A fake `colmap` shell script with the given body; returns its path.
std::string FakeColmap(const TempDir& dir, const std::string& body) {
  const std::string path = dir.File("bin/colmap");
  std::filesystem::create_directories(dir.File("bin"));
  WriteFileBytes(path, "#!/bin/sh\n" + body + "\n");
  std::filesystem::permissions(path, std::filesystem::perms::owner_all);
  return path;
}

// A fake `colmap` whose other steps succeed and whose mapper writes a text model into
// <--output_path>/0 with `images_txt` (printf format) as images.txt; returns its path.
std::string FakeMapper(const TempDir& dir, const std::string& images_txt) {
  return FakeColmap(dir,
                    "[ \"$1\" = mapper ] || exit 0\n"
                    "out=\"\"; prev=\"\"\n"
                    "for a in \"$@\"; do [ \"$prev\" = --output_path ] && out=\"$a\"; prev=\"$a\"; done\n"
                    "mkdir -p \"$out/0\"\n"
                    "echo '1 PINHOLE 640 480 500 500 320 240' > \"$out/0/cameras.txt\"\n"
                    "printf '" + images_txt + "' > \"$out/0/images.txt\"\n"
                    ": > \"$out/0/points3D.txt\"\n"
                    "exit 0");
}

// An image folder with two (empty) "images"; the fakes never open them.
std::string FakeImages(const TempDir& dir) {
  std::filesystem::create_directories(dir.File("images/sub"));
  WriteFileBytes(dir.File("images/a.JPG"), "");
  WriteFileBytes(dir.File("images/sub/b.png"), "");
  WriteFileBytes(dir.File("images/notes.txt"), "");
  return dir.File("images");
}

TEST(ColmapRunnerTest, ListsImagesRecursively) {
  TempDir dir;
  EXPECT_EQ(ListImageFiles(FakeImages(dir)), (std::vector<std::string>{"a.JPG", "sub/b.png"}));
}

TEST(ColmapRunnerTest, MissingColmapOnPathIsAClearError) {
  TempDir dir;
  const std::string images = FakeImages(dir);
  std::filesystem::create_directories(dir.File("empty_bin"));
  ScopedEnv path("PATH", dir.File("empty_bin"));
  EXPECT_EQ(FindExecutable("colmap"), "");
  ColmapRunnerOptions options;
  options.quiet = true;
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work"), options); }),
                 {"colmap executable 'colmap' not found on PATH", dir.File("empty_bin")});
  options.colmap = dir.File("no/such/colmap");
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work"), options); }),
                 {"'" + dir.File("no/such/colmap") + "' not found"});
  // Nothing was started, so no work folder was made.
  EXPECT_FALSE(std::filesystem::exists(dir.File("work")));
}

TEST(ColmapRunnerTest, FailingStepNamesExitCodeAndLog) {
  TempDir dir;
  const std::string images = FakeImages(dir);
  // Succeeds at feature extraction, fails at matching with exit code 3.
  FakeColmap(dir, "echo \"step $1\"\n[ \"$1\" = sequential_matcher ] && { echo boom >&2; exit 3; }\n"
                  "exit 0");
  ScopedEnv path("PATH", dir.File("bin") + ":/usr/bin:/bin");
  ColmapRunnerOptions options;
  options.quiet = true;
  const std::string log = dir.File("work/logs/2_sequential_matcher.log");
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work"), options); }),
                 {"sequential_matcher failed", "exit code 3", log});
  EXPECT_NE(ReadFileBytes(log).find("boom"), std::string::npos);  // stderr is in the log
  // The work folder now holds a database: a second run refuses to mix with it.
  WriteFileBytes(dir.File("work/database.db"), "");
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work"), options); }),
                 {dir.File("work"), "already holds a COLMAP run"});
}

TEST(ColmapRunnerTest, TooFewRegisteredImagesNamesThem) {
  TempDir dir;
  const std::string images = FakeImages(dir);
  // The "mapper" writes a text model registering only a.JPG of the two images.
  FakeMapper(dir, "1 1 0 0 0 0 0 1 1 a.JPG\\n\\n");
  ScopedEnv path("PATH", dir.File("bin") + ":/usr/bin:/bin");
  ColmapRunnerOptions options;
  options.quiet = true;
  options.min_registered_fraction = 0.75;
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work"), options); }),
                 {"registered only 1 of 2 images", "50% < minimum 75%", "not registered: sub/b.png",
                  dir.File("work/logs/3_mapper.log")});
  // At 50 % the same model is accepted and read back.
  options.min_registered_fraction = 0.5;
  const ColmapRunSummary run = RunColmap(images, dir.File("work2"), options);
  EXPECT_EQ(run.registered, (std::vector<std::string>{"a.JPG"}));
  EXPECT_EQ(run.unregistered, (std::vector<std::string>{"sub/b.png"}));
}

TEST(ColmapRunnerTest, RemapColmapMapsTheSameDatabaseAgainAndNamesBadFolders) {
  TempDir dir;
  const std::string images = FakeImages(dir);
  // The "mapper" writes a text model of both images wherever --output_path points.
  FakeMapper(dir, "1 1 0 0 0 0 0 1 1 a.JPG\\n\\n2 1 0 0 0 1 0 1 1 sub/b.png\\n\\n");
  ScopedEnv path("PATH", dir.File("bin") + ":/usr/bin:/bin");
  ColmapRunnerOptions options;
  options.quiet = true;
  // No database yet: nothing to map again.
  std::filesystem::create_directories(dir.File("empty"));
  ExpectContains(ErrorOf([&] { RemapColmap(images, dir.File("empty"), {}, "retry1", options); }),
                 {dir.File("empty"), "no COLMAP database.db"});
  const ColmapRunSummary first = RunColmap(images, dir.File("work"), options);
  WriteFileBytes(dir.File("work/database.db"), "");  // the fake extractor writes none
  options.random_seed = 7;
  const ColmapRunSummary again = RemapColmap(images, dir.File("work"), first, "retry1", options);
  EXPECT_EQ(again.registered, (std::vector<std::string>{"a.JPG", "sub/b.png"}));
  EXPECT_EQ(again.model_folder, dir.File("work/retry1/sparse/0"));
  ExpectContains(ReadFileBytes(dir.File("work/logs/3_mapper_retry1.log")),
                 {"--random_seed 7", dir.File("work/database.db")});
  // The first run's model stays where it was; the same name again is refused.
  EXPECT_TRUE(std::filesystem::exists(dir.File("work/sparse/0/images.txt")));
  ExpectContains(ErrorOf([&] { RemapColmap(images, dir.File("work"), first, "retry1", options); }),
                 {dir.File("work/retry1/sparse"), "already holds a model"});
}

TEST(ColmapRunnerTest, PassesHeadlessCpuAndFixedIntrinsicsFlags) {
  TempDir dir;
  const std::string images = FakeImages(dir);
  // Every step succeeds; the "mapper" writes no model.
  const std::string fake = FakeColmap(dir, "echo \"QT=$QT_QPA_PLATFORM args: $*\"\nexit 0");
  ColmapRunnerOptions options;
  options.quiet = true;
  options.colmap = fake;
  options.matcher = ColmapMatcher::kExhaustive;
  options.max_image_size = 640;
  options.num_threads = 2;  // extraction and matching; the mapper keeps its default 1
  options.known_intrinsics = ColmapKnownIntrinsics{ColmapCameraModel::kPinhole, {500, 501, 320, 240}};
  ExpectContains(ErrorOf([&] { RunColmap(images, dir.File("work dir"), options); }),
                 {"mapper reconstructed no model", dir.File("work dir/logs/3_mapper.log")});
  const std::string extract = ReadFileBytes(dir.File("work dir/logs/1_feature_extractor.log"));
  ExpectContains(extract, {"QT=offscreen", "--SiftExtraction.use_gpu 0",
                           "--ImageReader.single_camera 1", "--SiftExtraction.max_image_size 640",
                           "--ImageReader.camera_model PINHOLE",
                           "--ImageReader.camera_params 500,501,320,240",
                           "--SiftExtraction.num_threads 2",
                           // the path with a space survives as one argument (quoted in the log)
                           "'" + dir.File("work dir/database.db") + "'"});
  const std::string match = ReadFileBytes(dir.File("work dir/logs/2_exhaustive_matcher.log"));
  ExpectContains(match, {"exhaustive_matcher", "--SiftMatching.use_gpu 0",
                         "--SiftMatching.num_threads 2"});
  const std::string map = ReadFileBytes(dir.File("work dir/logs/3_mapper.log"));
  // One mapper thread (determinism, ColmapRunnerOptions::mapper_num_threads).
  ExpectContains(map, {"--Mapper.ba_refine_focal_length 0", "--Mapper.ba_refine_extra_params 0",
                       "--Mapper.ba_refine_principal_point 0", "--Mapper.num_threads 1"});

  const ColmapKnownIntrinsics three{ColmapCameraModel::kPinhole, {500, 501, 320}};
  EXPECT_FALSE(three.Check());  // PINHOLE needs 4 parameters
  ColmapRunnerOptions bad = options;
  bad.known_intrinsics = three;
  EXPECT_FALSE(bad.Check());
  EXPECT_TRUE(options.Check());
  ColmapRunnerOptions threads = options;
  threads.mapper_num_threads = 0;
  EXPECT_FALSE(threads.Check());
  threads.mapper_num_threads = -1;
  EXPECT_TRUE(threads.Check());
}

TEST(ColmapRunnerTest, IntrinsicsFromOpenCv) {
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 505, 239.5, 0, 0, 1;
  ColmapKnownIntrinsics a = ColmapIntrinsicsFromOpenCv(K, {});
  EXPECT_EQ(a.model, ColmapCameraModel::kPinhole);
  EXPECT_EQ(a.params, (std::vector<double>{500, 505, 320, 240}));  // +0.5 px pixel convention
  EXPECT_TRUE(a.Check());
  a = ColmapIntrinsicsFromOpenCv(K, {0.1, -0.02, 0.001, 0.002, 0.0});
  EXPECT_EQ(a.model, ColmapCameraModel::kOpenCv);
  EXPECT_EQ(a.params, (std::vector<double>{500, 505, 320, 240, 0.1, -0.02, 0.001, 0.002}));
  a = ColmapIntrinsicsFromOpenCv(K, {0.1, -0.02, 0.001, 0.002, 0.3});
  EXPECT_EQ(a.model, ColmapCameraModel::kFullOpenCv);
  ASSERT_EQ(a.params.size(), 12u);
  EXPECT_EQ(a.params[8], 0.3);
  EXPECT_EQ(a.params[11], 0.0);
  EXPECT_TRUE(a.Check());
  EXPECT_THROW(ColmapIntrinsicsFromOpenCv(K, {0.1, 0.2}), Error);
  K(0, 1) = 1.0;  // skew
  EXPECT_THROW(ColmapIntrinsicsFromOpenCv(K, {}), Error);
  // And back: a COLMAP camera's OpenCvK undoes the shift.
  ColmapCamera camera;
  camera.model = ColmapCameraModel::kPinhole;
  camera.params = {500, 505, 320, 240};
  EXPECT_EQ(camera.OpenCvK()(0, 2), 319.5);
  EXPECT_EQ(camera.OpenCvK()(1, 2), 239.5);
}

// The real 29-photo Lund street walk with the real COLMAP: nearly all frames registered.
// Takes about 2 minutes on 2 busy cores (feature matching dominates); overlap 5 is enough here
// and halves the matching time against COLMAP's default 10.
TEST(ColmapRunnerTest, LundSequenceRegistersNearlyAllFrames) {
  VIPCAP_REQUIRE_SHARED_DATA("sfm-lund");
  if (FindExecutable("colmap").empty()) GTEST_SKIP() << "colmap is not on PATH";
  TempDir dir;
  ColmapRunnerOptions options;
  options.max_image_size = 640;
  options.matcher = ColmapMatcher::kSequential;
  options.sequential_overlap = 5;
  options.min_registered_fraction = 27.0 / 29.0;
  const auto start = std::chrono::steady_clock::now();
  const ColmapRunSummary summary = RunColmap(shared_data, dir.File("work"), options);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cerr << "[colmap] Lund: " << summary.BriefReport() << "; total " << seconds << " s\n";
  EXPECT_EQ(summary.num_input_images, 29);
  EXPECT_GE(static_cast<int>(summary.registered.size()), 27);
  EXPECT_EQ(summary.registered.size() + summary.unregistered.size(), 29u);
  EXPECT_EQ(summary.model.num_registered_images(), static_cast<int>(summary.registered.size()));
  EXPECT_GT(summary.model.num_points(), 500);  // ~1300 seen with COLMAP 3.8
  EXPECT_GE(summary.model.MeanTrackLength(), 2.0);  // every point is seen at least twice
  ASSERT_EQ(summary.model.cameras.size(), 1u);      // single_camera
  const ColmapCamera& camera = summary.model.cameras.begin()->second;
  EXPECT_EQ(camera.width, 1024u);
  EXPECT_EQ(camera.height, 768u);
  // A phone camera has roughly 40-90 deg horizontal field of view (fx 500-1200 px), and most
  // runs refine to that. COLMAP's run-to-run variation (one RANSAC generator per thread) means
  // some runs self-calibrate this uncalibrated sequence to 146 or 225 px (seen on 2026-12-22,
  // still 29/29 registered): only a collapsed or exploded focal fails here.
  std::cerr << "[colmap] Lund: refined fx " << camera.fx() << " px\n";
  EXPECT_GT(camera.fx(), 50.0);
  EXPECT_LT(camera.fx(), 5000.0);

  // The walk is a path: consecutive registered frames are closer than the first and last.
  const ColmapImage* first = summary.model.FindImage("01.jpg");
  const ColmapImage* last = summary.model.FindImage("29.jpg");
  if (first && last) {
    const double span = (first->centre_in_world() - last->centre_in_world()).norm();
    const ColmapImage* second = summary.model.FindImage("02.jpg");
    if (second) {
      EXPECT_LT((first->centre_in_world() - second->centre_in_world()).norm(), span);
    }
  }

  // The text export of the same model (COLMAP's own writer) reads back identically.
  std::string output;
  const std::string txt = dir.File("txt");
  std::filesystem::create_directories(txt);
  ASSERT_EQ(testing::RunCommand("QT_QPA_PLATFORM=offscreen colmap model_converter --input_path '" +
                                    summary.model_folder + "' --output_path '" + txt +
                                    "' --output_type TXT",
                                &output),
            0)
      << output;
  const ColmapModel text = ReadColmapModel(txt);
  EXPECT_EQ(text.format, ColmapModelFormat::kText);
  EXPECT_EQ(text.RegisteredImageNames(), summary.model.RegisteredImageNames());
  EXPECT_EQ(text.num_points(), summary.model.num_points());
  for (const auto& [id, image] : summary.model.images) {
    EXPECT_LT((text.images.at(id).centre_in_world() - image.centre_in_world()).norm(), 1e-6);
  }
}

}  // namespace
}  // namespace vipcap
