// vipcap calib camera: camera intrinsics from photos or videos of a chessboard or an AprilTag
// board (docs/camera-calibration.md). The file it writes is a capture's camera.yaml
// (datasets/formats/camera_yaml.h reads it).
//
// This file owns the `calib` subcommand group; further calibration commands (IMU/camera
// alignment) belong here as more subcommands of the same group.
#include <algorithm>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "calib/camera_calibration.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/board.h"

namespace vipcap::apps {
namespace {

struct CalibCameraArgs {
  std::vector<std::string> inputs;
  std::string board = "chessboard";
  std::string board_json;
  std::string out;
  CameraCalibrationOptions options;
  CalibrationInputOptions input;
  bool quiet = false;
  // Which board options were given (each board kind accepts only its own).
  std::vector<std::string> chessboard_given, grid_given, tag_given;
};

// The board options must fit the board kind: one-line errors naming the options.
void ResolveBoard(CalibCameraArgs* a) {
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
  };
  CameraCalibrationOptions& o = a->options;
  if (a->board == "chessboard") {
    o.board = CalibrationBoardKind::kChessboard;
    std::vector<std::string> extra = a->grid_given;
    extra.insert(extra.end(), a->tag_given.begin(), a->tag_given.end());
    if (!a->board_json.empty()) extra.push_back("--board-json");
    if (!extra.empty()) {
      throw Error(StrCat("calib camera: ", join(extra),
                         " belong to --board apriltag-grid, not to a chessboard"));
    }
    if (a->chessboard_given.size() != 3) {
      throw Error("calib camera: a chessboard needs --cols, --rows (inner corners) and --square "
                  "(m)");
    }
    return;
  }
  o.board = CalibrationBoardKind::kAprilTagGrid;
  if (!a->chessboard_given.empty()) {
    throw Error(StrCat("calib camera: ", join(a->chessboard_given),
                       " belong to --board chessboard; an AprilTag grid takes --tag-cols, "
                       "--tag-rows, --tag-size, --tag-spacing (or --board-json)"));
  }
  if (!a->board_json.empty()) {
    if (!a->grid_given.empty()) {
      throw Error(StrCat("calib camera: give either --board-json or ", join(a->grid_given),
                         ", not both"));
    }
    const Board board = ReadBoardJson(a->board_json);  // InputError naming the file and key
    if (std::find(a->tag_given.begin(), a->tag_given.end(), "--family") != a->tag_given.end() &&
        o.tag_family != board.family) {
      throw InputError(a->board_json, "the board's family is ", board.family, " but --family says ",
                       o.tag_family);
    }
    o.tag_family = board.family;
    o.tag_layout.clear();
    for (const BoardTag& tag : board.tags) o.tag_layout[tag.id] = tag.corners_in_board;
    o.tag_layout_source = a->board_json;
    return;
  }
  for (const char* needed : {"--tag-cols", "--tag-rows", "--tag-size"}) {
    if (std::find(a->grid_given.begin(), a->grid_given.end(), needed) == a->grid_given.end()) {
      throw Error(StrCat("calib camera: --board apriltag-grid needs --tag-cols, --tag-rows, "
                         "--tag-size (m) and optionally --tag-spacing (m), or --board-json; ",
                         needed, " is missing"));
    }
  }
}

int RunCalibCamera(CalibCameraArgs a) {
  ResolveBoard(&a);
  std::string problem;
  if (!a.options.Check(&problem)) throw Error(StrCat("calib camera: ", problem));
  if (!a.input.Check(&problem)) throw Error(StrCat("calib camera: ", problem));
  // Refuse an --out that is an input (a file or a folder) before reading anything.
  CheckNotAnInput(a.out, a.inputs);
  const std::vector<CalibrationImage> views = ListCalibrationViews(a.inputs, a.input);
  std::vector<std::string> files;
  for (const CalibrationImage& v : views) files.push_back(v.path);
  CheckNotAnInput(a.out, files);
  Progress::Message("calib", StrCat(views.size(), " views, ", a.options.BoardDescription()),
                    a.quiet);
  const CameraCalibrationResult result = CalibrateCamera(
      views, a.options, [&](int k, int total, const CalibrationView& v) {
        std::string found = StrCat("board found (", v.corners_in_image.size(), " corners");
        if (a.options.board == CalibrationBoardKind::kAprilTagGrid) {
          found += StrCat(", ", v.num_tags, " tags");
        }
        found += ")";
        Progress::Message("calib",
                          StrCat("image ", k + 1, "/", total, " ", v.name, ": ",
                                 v.board_found ? found : StrCat(v.rejection, ", rejected")),
                          a.quiet);
      });
  const std::vector<std::string> rejected = result.RejectedNames();
  if (!rejected.empty()) {
    std::string names;
    for (const std::string& n : rejected) names += (names.empty() ? "" : ", ") + n;
    Progress::Message("calib", StrCat(rejected.size(), " rejected (no board): ", names), a.quiet);
  }
  Progress::Message("calib", result.BriefReport(), a.quiet);
  WriteCameraCalibrationYaml(a.out, result, a.options);
  Progress::Message("calib", StrCat("wrote ", a.out), a.quiet);
  return 0;
}

}  // namespace

void RegisterCalibCommands(CLI::App& app, CommandRegistry& registry) {
  CLI::App* calib = app.add_subcommand("calib", "Calibration: camera intrinsics");
  calib->require_subcommand(1);

  CLI::App* cam = calib->add_subcommand(
      "camera",
      "Camera intrinsics from photos or videos of a chessboard or an AprilTag grid; writes a "
      "capture's camera.yaml (docs/camera-calibration.md)");
  auto args = std::make_shared<CalibCameraArgs>();
  CameraCalibrationOptions& o = args->options;
  cam->add_option("INPUTS", args->inputs,
                  "Photos of the board (files and/or folders of *.png, *.jpg, ...) and/or video "
                  "files (*.avi, *.mp4, ...); one camera, one resolution")
      ->required();
  cam->add_option("--board", args->board, "Board kind")
      ->check(CLI::IsMember({"chessboard", "apriltag-grid"}))
      ->capture_default_str();
  CLI::Option* cols = cam->add_option("--cols", o.cols,
                                      "Chessboard: inner corners along a board row (squares − 1)")
                          ->check(CLI::Range(2, 1000));
  CLI::Option* rows = cam->add_option("--rows", o.rows,
                                      "Chessboard: inner corners along a board column (squares − 1)")
                          ->check(CLI::Range(2, 1000));
  CLI::Option* square =
      cam->add_option("--square", o.square_size_m, "Chessboard: square side in metres (25 mm = 0.025)")
          ->check(CLI::PositiveNumber);
  CLI::Option* tag_cols =
      cam->add_option("--tag-cols", o.tag_cols, "AprilTag grid: tags per row")->check(CLI::Range(1, 1000));
  CLI::Option* tag_rows =
      cam->add_option("--tag-rows", o.tag_rows, "AprilTag grid: tags per column")->check(CLI::Range(1, 1000));
  CLI::Option* tag_size = cam->add_option(
      "--tag-size", o.tag_size_m, "AprilTag grid: edge of a tag's outer black square in metres");
  CLI::Option* tag_spacing = cam->add_option(
      "--tag-spacing", o.tag_spacing_m,
      "AprilTag grid: gap between neighbouring tags in metres (Kalibr's ratio × tag size)");
  CLI::Option* first_id =
      cam->add_option("--tag-first-id", o.tag_first_id, "AprilTag grid: id of the top-left tag (ids row-major)");
  CLI::Option* family = cam->add_option("--family", o.tag_family, "AprilTag family")
                            ->capture_default_str();
  CLI::Option* min_tags =
      cam->add_option("--min-tags", o.min_tags, "AprilTag board: tags a view needs to be used")
          ->capture_default_str();
  cam->add_option("--board-json", args->board_json,
                  "AprilTag board layout (docs/capture-format.md \"AprilTag board\") instead of "
                  "the --tag-* grid options");
  cam->add_option("--every", args->input.video_every,
                  "Videos: use every N-th frame (0: spread over at most --max-views frames)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  cam->add_option("--max-views", args->input.max_video_views, "Videos: at most this many frames each")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cam->add_option("--out", args->out, "Output camera.yaml (never one of the inputs)")
      ->required();
  cam->add_flag("--fix-aspect", o.fix_aspect_ratio, "Estimate one focal length (fx = fy)");
  cam->add_flag("--zero-tangential", o.zero_tangential, "Fix tangential distortion p1 = p2 = 0");
  cam->add_flag("--k3", o.estimate_k3,
                "Also estimate k3 (default k3 = 0: for ordinary lenses k3 mostly fits noise)");
  cam->add_option("--refine-window", o.refine_half_window_px,
                  "Chessboard: cornerSubPix half window in px (0: no sub-pixel refinement)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  cam->add_option("--min-views", o.min_views, "Views with a found board needed")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  cam->add_flag("--quiet", args->quiet, "No progress on stderr");
  cam->callback([&registry, args, cols, rows, square, tag_cols, tag_rows, tag_size, tag_spacing,
                 first_id, family, min_tags] {
    auto given = [](std::initializer_list<CLI::Option*> options) {
      std::vector<std::string> names;
      for (CLI::Option* opt : options) {
        if (opt->count() > 0) names.push_back(opt->get_name());
      }
      return names;
    };
    args->chessboard_given = given({cols, rows, square});
    args->grid_given = given({tag_cols, tag_rows, tag_size, tag_spacing, first_id});
    args->tag_given = given({family, min_tags});
    registry.Select([=] { return RunCalibCamera(*args); });
  });
}

}  // namespace vipcap::apps
