// AprilTag board layout: tag id → the 3D positions of its four corners in the board frame F^B
// (docs/capture-format.md, "AprilTag board").
//
// Corner order = libapriltag's detection order. apriltag_detection_t::p[i] is the homography
// image of the ideal tag corner i = (−1, +1), (+1, +1), (+1, −1), (−1, −1), and
// estimate_tag_pose() pairs p[i] with the object point i = (−s/2, +s/2, 0), (+s/2, +s/2, 0),
// (+s/2, −s/2, 0), (−s/2, −s/2, 0) in the tag frame (x right, y down, z into the tag, s the tag
// size). Seen from the front with the tag upright that is bottom-left, bottom-right, top-right,
// top-left: counter-clockwise in the image (y down), as apriltag.h says. A board file lists, for
// each tag, the board-frame positions of those same four object points, in that order, so
// detection corner i ↔ corners[i] with no re-ordering.
//
// Units: metres. tag_size_m is the edge of the tag's outer black square (the square whose
// corners the detector returns), as libapriltag's tagsize.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "vision/apriltag_family.h"

namespace vipcap {

struct BoardTag {
  int id = 0;                                       // tag id in the family, ≥ 0
  std::array<Eigen::Vector3d, 4> corners_in_board;  // m, libapriltag corner order
};

struct Board {
  std::string family = "tag36h11";  // libapriltag family name
  double tag_size_m = 0.0;          // outer black square edge (m), > 0
  std::vector<BoardTag> tags;       // unique ids, in file order
  // The board-frame direction that points straight up (against gravity), where the board is
  // mounted level (board.json "up"; e.g. (0, −1, 0) for an upright grid board on a wall, (0, 0,
  // −1) for one lying face up on the floor). Unit. Unset: the board's tilt is unknown.
  std::optional<Eigen::Vector3d> up_in_board;

  // nullptr if the board has no tag with that id.
  const BoardTag* Find(int id) const;
  // Family known, tag_size_m > 0, ≥ 1 tag, unique ids ≥ 0, finite corners, each tag a square
  // of side tag_size_m (5 % + 1 mm tolerance, catching mm-vs-m and mis-ordered corners) that is
  // planar (1 mm). On failure returns false and says which tag.
  bool Check(std::string* problem = nullptr) const;
};

// A regular grid of tags on a plane: the board frame has its origin at the top-left corner of
// the top-left tag, x to the right along a row, y down along a column, z into the board (each
// tag's frame is the board frame translated to the tag centre). Rows are numbered from the top;
// ids run row-major from first_id.
struct BoardGrid {
  int rows = 0;           // tags per column, > 0
  int cols = 0;           // tags per row, > 0
  double tag_size_m = 0;  // outer black square edge (m), > 0
  double spacing_m = 0;   // gap between neighbouring tags, edge to edge (m), ≥ 0
  int first_id = 0;       // id of the top-left tag, ≥ 0
  bool Check(std::string* problem = nullptr) const;
};

// The grid's tags with their corners (tag centre of row r, column c:
// ((c + 1/2) pitch − spacing/2, (r + 1/2) pitch − spacing/2, 0), pitch = size + spacing).
Board MakeGridBoard(const BoardGrid& grid, const std::string& family = "tag36h11");

// The libapriltag family names vipcap accepts: KnownAprilTagFamilies() (vision/apriltag_family.h).

// Board JSON, either explicit:
//   {"family": "tag36h11", "tag_size_m": 0.16,
//    "tags": [{"id": 0, "corners": [[x, y, z], [x, y, z], [x, y, z], [x, y, z]]}, ...]}
// or a grid:
//   {"family": "tag36h11", "tag_size_m": 0.16,
//    "grid": {"rows": 4, "cols": 6, "spacing_m": 0.04, "first_id": 0}}
// Optional "format": "vipcap-board". Unknown keys are errors (typos). InputError naming the file
// and key (with nlohmann's line/column for invalid JSON) for every structural problem and for
// what Board::Check rejects.
Board ReadBoardJson(const std::string& path);
Board ParseBoardJson(const std::string& text, const std::string& path);
// Writes the explicit form (exact round trip). Atomic. Throws Error if !board.Check().
void WriteBoardJson(const std::string& path, const Board& board);

}  // namespace vipcap
