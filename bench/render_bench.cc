// The synthetic-capture renderer (datasets/synth/render.h) at the default synth size, 320×240 with
// 2× supersampling: background + board only, with one and two built-in bodies, with a
// distorted camera, and the one-off scene construction. The baseline for ratios is
// BM_RenderBackground in the same run.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "datasets/formats/board.h"
#include "datasets/synth/render.h"

namespace vipcap {
namespace {

CameraIntrinsics Camera() {
  CameraIntrinsics c;
  c.image_width = 320;
  c.image_height = 240;
  c.camera_matrix << 300, 0, 159.5, 0, 300, 119.5, 0, 0, 1;
  c.distortion = Eigen::VectorXd::Zero(5);
  return c;
}


// A 4×6 board of 16 cm tags on the +z wall.
Board WallBoard() {
  Board board = MakeGridBoard(BoardGrid{4, 6, 0.16, 0.04, 0});
  for (BoardTag& tag : board.tags) {
    for (Eigen::Vector3d& c : tag.corners_in_board) c = Eigen::Vector3d(0.6 - c.x(), 0.8 - c.y(), 4.999);
  }
  return board;
}

const Scene& TheScene() {
  static const Scene scene = MakeSyntheticScene(SceneOptions{}, WallBoard());
  return scene;
}

std::vector<RenderMesh> People(int n) {
  const BodyModel& model = BuiltinBodyModel();
  std::vector<RenderMesh> meshes;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd pose = Eigen::VectorXd::Zero(72);
    pose[3 * kLeftShoulder + 2] = -1.2;
    pose[3 * kRightShoulder + 2] = 1.2;
    const BodyEvaluation body = EvaluateBody(model, pose, Eigen::VectorXd::Zero(10), Eigen::Vector3d(-0.5 + i, 0, 1.5));
    RenderMesh mesh;
    mesh.vertices_in_world = body.vertices;
    mesh.faces = &model.data().faces;
    meshes.push_back(mesh);
  }
  return meshes;
}

const Eigen::Matrix4d kView = CamFromWorldLookingAt(Eigen::Vector3d(0.3, 0.4, -1.5), Eigen::Vector3d(0, -0.3, 3));

void BM_RenderBackground(benchmark::State& state) {
  const Scene& scene = TheScene();
  const CameraIntrinsics intr = Camera();
  for (auto _ : state) benchmark::DoNotOptimize(RenderFrame(scene, {}, intr, kView).data);
}
BENCHMARK(BM_RenderBackground)->Unit(benchmark::kMillisecond);

void BM_RenderWithPeople(benchmark::State& state) {
  const Scene& scene = TheScene();
  const CameraIntrinsics intr = Camera();
  const std::vector<RenderMesh> people = People(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(RenderFrame(scene, people, intr, kView).data);
  state.counters["faces"] = static_cast<double>(BuiltinBodyModel().num_faces() * state.range(0));
}
BENCHMARK(BM_RenderWithPeople)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_RenderSupersample(benchmark::State& state) {
  const Scene& scene = TheScene();
  const CameraIntrinsics intr = Camera();
  const std::vector<RenderMesh> people = People(1);
  RenderOptions ro;
  ro.supersample = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(RenderFrame(scene, people, intr, kView, ro).data);
}
BENCHMARK(BM_RenderSupersample)->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond);

void BM_RenderDistorted(benchmark::State& state) {
  const Scene& scene = TheScene();
  CameraIntrinsics intr = Camera();
  intr.distortion << -0.25, 0.08, 0.001, -0.0015, -0.01;
  const std::vector<RenderMesh> people = People(1);
  RenderFrame(scene, people, intr, kView);  // builds the per-thread distortion map once
  for (auto _ : state) benchmark::DoNotOptimize(RenderFrame(scene, people, intr, kView).data);
}
BENCHMARK(BM_RenderDistorted)->Unit(benchmark::kMillisecond);

void BM_RenderVga(benchmark::State& state) {
  const Scene& scene = TheScene();
  CameraIntrinsics intr = Camera();
  intr.image_width = 640;
  intr.image_height = 480;
  intr.camera_matrix << 600, 0, 319.5, 0, 600, 239.5, 0, 0, 1;
  const std::vector<RenderMesh> people = People(1);
  for (auto _ : state) benchmark::DoNotOptimize(RenderFrame(scene, people, intr, kView).data);
}
BENCHMARK(BM_RenderVga)->Unit(benchmark::kMillisecond);

void BM_MakeSyntheticScene(benchmark::State& state) {
  const Board board = WallBoard();
  for (auto _ : state) benchmark::DoNotOptimize(MakeSyntheticScene(SceneOptions{}, board).quads.size());
}
BENCHMARK(BM_MakeSyntheticScene)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vipcap
