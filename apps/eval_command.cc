// vipcap eval: a result against a reference, 3DPW protocol + SIP metrics + camera error.
#include <iostream>

#include "apps/commands.h"
#include "body/model_io.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/eval/pw3d_files.h"

namespace vipcap::apps {
namespace {

struct EvalArgs {
  std::string pred, ref, out, model = "builtin", ref_model, male_model, female_model;
  std::string frame = "camera";
  double fps = 30.0;
  bool per_frame = false, quiet = false;
};

int RunEval(const EvalArgs& args) {
  if (!args.out.empty()) {
    CheckNotAnInput(args.out, {args.pred, args.ref, args.model, args.ref_model, args.male_model,
                               args.female_model});
  }
  // Either file may be a result.npz or a 3DPW pickle; the prediction may also be a 3DPW
  // challenge prediction (jointPositions, orientations: no SMPL parameters).
  const NpzFile pred_arrays = ReadResultArrays(args.pred);
  const bool joint_prediction = IsJointPrediction(pred_arrays);
  const Result ref = ResultFromArrays(ReadResultArrays(args.ref));
  std::shared_ptr<const BodyModel> pred_model = LoadBodyModel(args.model);
  std::shared_ptr<const BodyModel> ref_model =
      args.ref_model.empty() ? pred_model : LoadBodyModel(args.ref_model);
  std::shared_ptr<const BodyModel> male, female;
  if (!args.male_model.empty()) male = LoadBodyModel(args.male_model);
  if (!args.female_model.empty()) female = LoadBodyModel(args.female_model);
  // Per person: the gendered model where one is given (3DPW's convention), else the default.
  auto models_for = [&](const Result& result, const BodyModel* fallback) {
    std::vector<const BodyModel*> models;
    for (const std::string& gender : result.genders) {
      if (gender == "m" && male) models.push_back(male.get());
      else if (gender == "f" && female) models.push_back(female.get());
      else models.push_back(fallback);
    }
    return models;
  };
  ResultEvaluationOptions options;
  options.frame = args.frame == "world" ? EvaluationFrame::kWorld : EvaluationFrame::kCamera;
  options.metrics.fps = args.fps;
  Progress::Message("eval", StrCat(ref.num_persons(), " person(s), ", ref.num_frames(),
                                   " frames, compared in the ", args.frame, " frame",
                                   joint_prediction ? " (3DPW challenge prediction)" : ""),
                    args.quiet);
  EvaluationReport report;
  if (joint_prediction) {
    report = EvaluateJointPrediction(JointPredictionFromArrays(pred_arrays), args.pred, ref,
                                     args.ref, models_for(ref, ref_model.get()), options);
  } else {
    const Result pred = ResultFromArrays(pred_arrays);
    report = EvaluateResult(pred, args.pred, models_for(pred, pred_model.get()), ref, args.ref,
                            models_for(ref, ref_model.get()), options);
  }
  std::cout << report.FormatTable();
  if (!args.out.empty()) {
    nlohmann::json json = report.ToJson(args.per_frame);
    json["prediction"] = args.pred;
    json["reference"] = args.ref;
    json["frame"] = args.frame;
    WriteTextAtomically(args.out, json.dump(2) + "\n");
    Progress::Message("eval", StrCat("wrote ", args.out), args.quiet);
  }
  return 0;
}

}  // namespace

void RegisterEvalCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "eval", "Evaluate a result against a reference (3DPW protocol, SIP metrics, camera)");
  auto args = std::make_shared<EvalArgs>();
  cmd->add_option("--pred", args->pred,
                  "Prediction: result.npz, 3DPW .pkl, or 3DPW challenge prediction (.pkl/.npz "
                  "with jointPositions [+ orientations], camera frame)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--ref", args->ref, "Reference: result.npz or a 3DPW sequence .pkl")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Write the report as JSON here");
  cmd->add_option("--model", args->model, "Body model of the prediction: builtin or SMPL .npz")
      ->capture_default_str();
  cmd->add_option("--ref-model", args->ref_model,
                  "Body model of the reference (default: the same as --model)");
  cmd->add_option("--male-model", args->male_model,
                  "Body model for persons with gender 'm' in either result (e.g. SMPL male)");
  cmd->add_option("--female-model", args->female_model,
                  "Body model for persons with gender 'f' in either result (e.g. SMPL female)");
  cmd->add_option("--frame", args->frame, "Compare in each result's camera frame (3DPW) or world")
      ->check(CLI::IsMember({"camera", "world"}))
      ->capture_default_str();
  cmd->add_option("--fps", args->fps, "Video frame rate for jitter (Hz)")->capture_default_str();
  cmd->add_flag("--per-frame", args->per_frame, "Include per-frame errors in the JSON report");
  cmd->add_flag("--quiet", args->quiet, "No progress on stderr");
  cmd->callback([&registry, args] { registry.Select([=] { return RunEval(*args); }); });
}

}  // namespace vipcap::apps
