// `vipcap synth` time for a 30 s capture (1 wearer, builtin:walk, realistic profile):
//   * ImuOnly        SynthesizeCapture + WriteSynthCapture with video off (10 sensors, 60 Hz)
//   * Video/W        the same with video at W × 0.75 W (898 frames at 30 Hz, 1 bystander):
//                    synthesis (camera, boards, detections with occlusion raster) and writing
//                    (rendering dominates); counters split the two and give ms per frame.
// Each runs once (Iterations(1)): the video case takes tens of seconds on a shared machine.
// Ratios within one run (video / IMU-only) are what to compare across machines.
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "body/builtin_model.h"
#include "datasets/synth/synth.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;

std::string BenchFolder(const std::string& name) {
  return (fs::temp_directory_path() /
          ("vipcap_synth_bench_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void RunSynth(benchmark::State& state, bool video, int width) {
  BuiltinBodyModel();  // model construction is not part of the synth time
  SynthOptions o;
  o.motion = "builtin:walk";
  o.seconds = 30.0;
  o.noise = MakeNoiseProfile(SynthProfile::kRealistic);
  o.video = video;
  o.bystanders = video ? 1 : 0;
  o.image_width = width;
  o.image_height = width * 3 / 4;
  const std::string folder = BenchFolder(video ? "video" : "imu");
  double synth_s = 0.0, write_s = 0.0;
  int frames = 0;
  for (auto _ : state) {
    fs::remove_all(folder);
    const auto t0 = std::chrono::steady_clock::now();
    const SynthCapture cap = SynthesizeCapture(o);
    synth_s = Seconds(t0);
    const auto t1 = std::chrono::steady_clock::now();
    WriteSynthCapture(cap, folder);
    write_s = Seconds(t1);
    frames = cap.num_video_frames();
  }
  fs::remove_all(folder);
  state.counters["synthesize_s"] = synth_s;
  state.counters["write_s"] = write_s;
  state.counters["frames"] = frames;
  if (frames > 0) state.counters["write_ms_per_frame"] = 1000.0 * write_s / frames;
}

void BM_Synth30sImuOnly(benchmark::State& state) { RunSynth(state, false, 320); }
BENCHMARK(BM_Synth30sImuOnly)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

void BM_Synth30sVideo(benchmark::State& state) {
  RunSynth(state, true, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_Synth30sVideo)->Arg(320)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace vipcap
