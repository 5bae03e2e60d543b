// vipcap associate: which 2D detection of each video frame belongs to which IMU wearer
// (docs/association.md, "`vipcap associate` and association.json").
#include <filesystem>
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "pipeline/associate_stage.h"
#include "pipeline/camera_trajectory_io.h"

namespace vipcap::apps {
namespace {

struct AssociateArgs {
  std::string capture, camera, out;
  std::vector<std::string> sip;  // one per wearer, capture.json person order
  bool quiet = false;
};

// A `vipcap sip` output folder or its result.npz.
std::string ResultPath(const std::string& dir_or_result) {
  if (std::filesystem::is_directory(dir_or_result)) return dir_or_result + "/result.npz";
  return dir_or_result;
}

int RunAssociate(const AssociateArgs& a) {
  const Capture capture = ReadCapture(a.capture);
  if (!capture.video || !capture.detections) {
    throw InputError(capture.ManifestPath(), "detections: the capture has no 2D detections");
  }
  const int num_frames = capture.video->num_frames;
  if (a.sip.size() != capture.persons.size()) {
    throw InputError("--sip", a.sip.size(), " results given, the capture has ",
                     capture.persons.size(), " persons (give one per person, in capture.json "
                     "order)");
  }
  std::vector<std::string> inputs = {capture.ManifestPath(), a.camera};
  std::vector<WearerJoints> wearers;
  for (size_t p = 0; p < a.sip.size(); ++p) {
    const std::string path = ResultPath(a.sip[p]);
    if (!std::filesystem::exists(path)) throw InputError(path, "no such file (--sip)");
    inputs.push_back(path);
    const Result result = ReadResult(path);
    wearers.push_back(WearerJointsFromResult(result, capture.persons[p].id, num_frames, path));
    Progress::Message("associate", StrCat(capture.persons[p].id, " <- ", path), a.quiet);
  }

  const CameraTrajectoryFile trajectory = ReadCameraTrajectory(a.camera);
  if (trajectory.num_frames() != num_frames) {
    throw InputError(a.camera, "frames: ", trajectory.num_frames(), " entries, the capture has ",
                     num_frames, " video frames");
  }
  const AssociationCamera camera = AssociationCameraFromTrajectory(trajectory);
  Progress::Message("associate",
                    StrCat("camera: ", trajectory.num_valid(), "/", num_frames, " valid frames (",
                           trajectory.method, trajectory.metric ? "" : ", not metric", ")"),
                    a.quiet);

  const std::string out_path = a.out + "/" + kAssociationFileName;
  CheckNotAnInput(out_path, inputs);
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec || !std::filesystem::is_directory(a.out)) {
    throw InputError("--out", a.out, ": cannot create the folder", ec ? ": " + ec.message() : "");
  }

  const AssociateStageOutput output =
      RunAssociation(capture, wearers, camera, AssociateStageOptions(), a.quiet);
  WriteAssociation(out_path, output.association, &output.summary);
  Progress::Message("associate", StrCat("wrote ", out_path), a.quiet);
  std::cout << output.summary.BriefReport() << " -> " << out_path << "\n";
  return 0;
}

}  // namespace

void RegisterAssociateCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "associate", "Assign 2D detections to IMU wearers per video frame: association.json");
  auto a = std::make_shared<AssociateArgs>();
  cmd->add_option("CAPTURE", a->capture, "Capture folder (or its capture.json)")->required();
  cmd->add_option("--sip", a->sip,
                  "vipcap sip output folder or result.npz, one per person in capture.json order")
      ->required();
  cmd->add_option("--camera", a->camera, "camera_trajectory.json (vipcap camera)")->required();
  cmd->add_option("--out", a->out, "Output folder: association.json")->required();
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->callback([&registry, a] { registry.Select([=] { return RunAssociate(*a); }); });
}

}  // namespace vipcap::apps
