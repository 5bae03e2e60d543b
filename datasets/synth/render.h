// A small software renderer for synthetic captures (`vipcap synth`): textured planar quads
// (ground, backdrop walls, AprilTag boards) and flat-shaded triangle meshes (people), seen by a
// pinhole camera with OpenCV's distortion model, z-buffered, anti-aliased by supersampling and
// with mipmapped, anisotropic texture filtering so that the images are clean for SIFT/COLMAP
// and the tags decode exactly with libapriltag.
//
// Frames (docs/ARCHITECTURE.md): world metres, y up; camera OpenCV's (x right, y down,
// z forward); image pixels with (0, 0) the centre of the top-left pixel. A world point X is
// drawn at pixel K · distort((R X + t) / z) (cam_from_world = [R t]) — exactly what
// ProjectPoint() returns, so ground-truth 2D positions and the image agree.
//
// Quads. A TexturedQuad covers origin + s·u_axis + t·v_axis, s, t ∈ [0, 1]. Its texture spans
// the quad exactly: texel (col, row) covers s ∈ [col, col+1]/cols, t ∈ [row, row+1]/rows, so
// texel centres are at s = (col + ½)/cols, t = (row + ½)/rows (OpenCV's pixel-centre
// convention applied to the texture: texture coordinate (s·cols − ½, t·rows − ½)). Seen from
// its *front* the texture appears as the image does on screen (u_axis to the right, v_axis
// down); the front is the side −(u_axis × v_axis) points to. A two-sided quad shows its
// texture mirrored from behind; a one-sided quad shows back_color_bgr from behind.
//
// Depth ties. Coplanar quads (a tag on its board plate on a wall) are resolved by `layer`:
// a quad of a higher layer wins over one of a lower layer within a relative depth of
// kLayerDepthBias per layer (1e-4: 0.5 mm at 5 m). Meshes are layer 0.
//
// Distortion. With non-zero distortion coefficients (OpenCV's k1, k2, p1, p2[, k3[, k4, k5,
// k6[, s1, s2, s3, s4]]]; the tilt terms τx, τy must be zero, else Error) the frame is rendered
// with an ideal pinhole camera covering the undistorted field of view and resampled (bilinear,
// at the supersampled resolution) at the exact undistorted position of every pixel, found by
// Newton iterations on OpenCV's forward model. The resampling map is cached per thread for the
// last intrinsics used. K's skew K(0, 1) is applied as part of K.
//
// Limits. Geometric edges (quad outlines, mesh silhouettes) are anti-aliased by the regular
// supersample² grid only, so an edge's position is quantised to 1/supersample px; texture edges
// (the tags' black/white modules, all texture detail) are filtered continuously and are
// sub-pixel exact. Mesh triangles with a vertex nearer than near_m are dropped, not clipped.
// No shadows, no lighting on quads (textures are shown as they are), one thread.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"

namespace vipcap {

inline constexpr double kLayerDepthBias = 1e-4;  // relative depth bias per quad layer

// A planar textured rectangle (parallelogram) in the world; see the conventions above.
struct TexturedQuad {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // world (m), texture's top-left corner
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX();  // world (m), full edge along texture cols
  Eigen::Vector3d v_axis = Eigen::Vector3d::UnitY();  // world (m), full edge along texture rows
  cv::Mat texture;                                    // CV_8UC3 (BGR) or CV_8UC1
  int layer = 0;               // depth-tie priority for coplanar quads (higher wins), ≥ 0
  bool two_sided = true;       // false: from behind the quad shows back_color_bgr
  Eigen::Vector3d back_color_bgr = {110, 110, 110};  // 0–255
  // Mipmap chain of `texture` (level 0 = texture, each next level half the size by 2×2 area
  // averaging, down to 1×1). Filled by BuildMipmaps(); if empty, RenderFrame builds a
  // temporary chain on every call (correct but slower for large textures).
  std::vector<cv::Mat> mipmaps;
};

// Fills quad->mipmaps from quad->texture. Throws Error for an empty texture or a type other
// than CV_8UC1/CV_8UC3.
void BuildMipmaps(TexturedQuad* quad);

// A triangle mesh drawn flat-shaded in one colour: color · (ambient + (1 − ambient) ·
// ((1 − headlight) · max(0, n·l) + headlight · max(0, n·v))), n the face normal turned towards
// the camera (both sides are lit), l the fixed world light, v the direction to the camera.
struct RenderMesh {
  RowMatrixX3d vertices_in_world;           // V×3 (m)
  const RowMatrixX3i* faces = nullptr;      // F×3 vertex ids, CCW seen from outside
  Eigen::Vector3d color_bgr = {180, 150, 120};  // 0–255
};

struct SceneOptions {
  uint32_t seed = 1;               // texture randomness
  double ground_half_size_m = 6;   // ground square centred at the origin, y = floor_y (m)
  double floor_y = 0.0;            // world y of the floor (m): vipcap worlds stand on y = 0
  double wall_distance_m = 5;      // four textured backdrop walls at this distance (m)
  double wall_height_m = 3.5;      // wall height above the floor (m)
  int ground_tiles = 3;            // the ground is ground_tiles² quads, 1–16
  int wall_tiles = 2;              // each wall is wall_tiles quads side by side, 1–16
  int texture_pixels = 1024;       // texture resolution of each ground/wall quad (px, long side)
  int tag_pixels_per_bit = 16;     // texture resolution of each tag quad (px per module)
  bool board_plate = true;         // a white plate behind each plane of board tags
  double plate_margin_modules = 2; // plate margin beyond the tag images (modules), ≥ 0
  bool Check() const;
};

struct Scene {
  std::vector<TexturedQuad> quads;
};

// A rich, non-repeating random texture for SfM: multi-octave colour noise under a "dead
// leaves" layer of shapes (discs, rings, star polygons, bars, lines; anti-aliased above 8 px)
// in random order, sizes following a power law (density ∝ size⁻³ from 4 px to a quarter of the
// long side, each octave of scale covering about the same area, as in natural images):
// distinct corners and blobs at every scale, nothing periodic. Deterministic in
// (cols, rows, seed). CV_8UC3. About 0.1 s for 1024².
cv::Mat MakeRandomTexture(int cols, int rows, uint32_t seed);

// Ground (ground_tiles² quads of texture_pixels², front facing up, covering ±ground_half_size_m)
// + four walls (front facing the origin, from floor_y to floor_y + wall_height_m, spanning
// ±wall_distance_m, wall_tiles quads each), every quad with its own MakeRandomTexture (so
// nothing repeats; defaults: 4 mm ground texels, 5 mm wall texels). Quad order: ground tiles,
// walls (+z, +x, −z, −x), then for the board: one one-sided quad per tag (layer 2, AprilTagImage with
// tag_pixels_per_bit) whose detected square lands exactly on the tag's four corners
// (board corners are in the world frame), and — with board_plate — per plane of tags one white
// one-sided plate (layer 1) covering all tag images of that plane plus plate_margin_modules
// (the detector's quiet zone, and no wall texture between tags). Mipmaps are built.
// Throws Error if !options.Check() or !board.Check() (a board with no tags is not allowed
// by Board::Check; pass a scene without a board by building it yourself).
Scene MakeSyntheticScene(const SceneOptions& options, const Board& board);
// The same without any board (ground and walls only).
Scene MakeSyntheticScene(const SceneOptions& options);

// The quads of one board tag / plate, as MakeSyntheticScene makes them (exposed for tests and
// custom scenes). TagQuad: the AprilTagImage of `id`, placed so its detected square's corners
// (libapriltag order, datasets/formats/board.h) are corners_in_world — exactly when the four corners
// form a parallelogram (any rigidly placed square tag does), else the best parallelogram.
TexturedQuad TagQuad(const std::string& family, int id,
                     const std::array<Eigen::Vector3d, 4>& corners_in_world, int pixels_per_bit);

struct RenderOptions {
  int supersample = 2;      // per-axis supersampling for anti-aliasing, 1–8
  double ambient = 0.35;    // mesh shading: ambient fraction, [0, 1]
  double headlight = 0.4;   // mesh shading: share of the diffuse light coming from the camera
                            // (so bodies seen against the key light are not black), [0, 1]
  double near_m = 0.05;     // near plane (m): mesh triangles with a vertex nearer are skipped
  Eigen::Vector3d light_direction_in_world = {0.3, 1.0, 0.5};  // towards the light, any length
  bool Check() const;
};

// Renders the scene and meshes (see the conventions above). Pixels that see nothing get a sky
// gradient (by the world elevation of the ray); pixels outside a strongly distorted camera's
// valid model region are black. Returns CV_8UC3 of intrinsics' size. Throws Error if
// intrinsics.Check() or options.Check() fails, for non-zero tilt coefficients, for a quad with
// an empty or wrongly typed texture, and for a mesh with null faces or out-of-range ids.
cv::Mat RenderFrame(const Scene& scene, const std::vector<RenderMesh>& meshes,
                    const CameraIntrinsics& intrinsics, const Eigen::Matrix4d& cam_from_world,
                    const RenderOptions& options = {});

// The pixel RenderFrame draws the world point at: K · distort(x/z, y/z) with x = R X + t.
// Returns false (pixel untouched) if the point is not in front of the camera (z ≤ 1e-9).
bool ProjectPoint(const CameraIntrinsics& intrinsics, const Eigen::Matrix4d& cam_from_world,
                  const Eigen::Vector3d& x_in_world, Eigen::Vector2d* pixel);

// OpenCV's distortion of a normalised image point (x/z, y/z) → distorted normalised point
// (before K). Throws Error for non-zero tilt terms.
Eigen::Vector2d DistortNormalized(const Eigen::VectorXd& distortion, const Eigen::Vector2d& xy);

// cam_from_world (OpenCV camera: x right, y down, z forward) of a camera at `center` looking at
// `target`, with no roll in a y-up world. The view direction must not be vertical.
Eigen::Matrix4d CamFromWorldLookingAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target);

}  // namespace vipcap
