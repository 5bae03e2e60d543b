#include "datasets/formats/board.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

using testing::TempDir;
using testing::WriteFileBytes;



// Shoelace signed area of a quadrilateral in (x, y), y pointing down as in images and tags.
double SignedArea(const std::array<Eigen::Vector2d, 4>& p) {
  double a = 0;
  for (int i = 0; i < 4; ++i) a += p[i].x() * p[(i + 1) % 4].y() - p[(i + 1) % 4].x() * p[i].y();
  return a / 2;
}

TEST(Board, GridExpandsToLibapriltagCorners) {
  BoardGrid grid;
  grid.rows = 2;
  grid.cols = 3;
  grid.tag_size_m = 0.1;
  grid.spacing_m = 0.02;
  grid.first_id = 5;
  const Board board = MakeGridBoard(grid);
  ASSERT_EQ(board.tags.size(), 6u);
  EXPECT_EQ(board.tags.front().id, 5);
  EXPECT_EQ(board.tags.back().id, 10);
  // Tag 6 = row 0, column 1: centre (1.5 · 0.12 − 0.01, 0.5 · 0.12 − 0.01) = (0.17, 0.05).
  const BoardTag* t = board.Find(6);
  ASSERT_NE(t, nullptr);
  const double h = 0.05;
  const Eigen::Vector3d c(0.17, 0.05, 0.0);
  EXPECT_TRUE(t->corners_in_board[0].isApprox(c + Eigen::Vector3d(-h, h, 0), 1e-12));
  EXPECT_TRUE(t->corners_in_board[1].isApprox(c + Eigen::Vector3d(h, h, 0), 1e-12));
  EXPECT_TRUE(t->corners_in_board[2].isApprox(c + Eigen::Vector3d(h, -h, 0), 1e-12));
  EXPECT_TRUE(t->corners_in_board[3].isApprox(c + Eigen::Vector3d(-h, -h, 0), 1e-12));
  // The top-left corner of the top-left tag is the origin; tag 8 (row 1, col 0) is below it.
  EXPECT_TRUE(board.Find(5)->corners_in_board[3].isZero(1e-15));
  EXPECT_NEAR(board.Find(8)->corners_in_board[3].y(), 0.12, 1e-15);
  EXPECT_EQ(board.Find(99), nullptr);
  std::string problem;
  EXPECT_TRUE(board.Check(&problem)) << problem;
}

TEST(Board, CornerWindingMatchesRealDetections) {
  // A camera looking at the board from the front, upright, sees the board's x, y as image
  // x, y (both right/down). The detector's corners wrap the same way as a tag's corners[0..3].
  const Board board = MakeGridBoard({1, 1, 0.16, 0.0, 0});
  std::array<Eigen::Vector2d, 4> tag;
  for (int i = 0; i < 4; ++i) tag[i] = board.tags[0].corners_in_board[i].head<2>();
  const double board_sign = SignedArea(tag) > 0 ? 1 : -1;

  VIPCAP_REQUIRE_SHARED_DATA("apriltag-photos");
  const std::regex number(R"(-?[0-9]+(\.[0-9]+)?)");
  int detections = 0;
  for (const auto& entry : std::filesystem::directory_iterator(shared_data)) {
    if (entry.path().extension() != ".txt") continue;
    std::ifstream in(entry.path());
    std::string line;
    while (std::getline(in, line)) {
      std::vector<double> v;
      for (auto it = std::sregex_iterator(line.begin(), line.end(), number);
           it != std::sregex_iterator(); ++it) {
        v.push_back(std::stod(it->str()));
      }
      if (v.size() != 9) continue;  // id, (x y) × 4
      std::array<Eigen::Vector2d, 4> p;
      for (int i = 0; i < 4; ++i) p[i] = Eigen::Vector2d(v[1 + 2 * i], v[2 + 2 * i]);
      EXPECT_EQ(SignedArea(p) > 0 ? 1 : -1, board_sign) << entry.path() << ": " << line;
      ++detections;
    }
  }
  EXPECT_GT(detections, 10);
}

TEST(Board, ExplicitRoundTripAndGridJson) {
  TempDir dir;
  const Board board = MakeGridBoard({3, 4, 0.08, 0.015, 2}, "tag25h9");
  WriteBoardJson(dir.File("board.json"), board);
  const Board back = ReadBoardJson(dir.File("board.json"));
  EXPECT_EQ(back.family, "tag25h9");
  EXPECT_EQ(back.tag_size_m, 0.08);
  ASSERT_EQ(back.tags.size(), board.tags.size());
  for (size_t t = 0; t < board.tags.size(); ++t) {
    EXPECT_EQ(back.tags[t].id, board.tags[t].id);
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(back.tags[t].corners_in_board[i], board.tags[t].corners_in_board[i]);  // exact
    }
  }
  const Board from_grid = ParseBoardJson(
      R"({"family": "tag25h9", "tag_size_m": 0.08,
          "grid": {"rows": 3, "cols": 4, "spacing_m": 0.015, "first_id": 2}})",
      "grid.json");
  ASSERT_EQ(from_grid.tags.size(), board.tags.size());
  EXPECT_EQ(from_grid.tags[7].corners_in_board[2], board.tags[7].corners_in_board[2]);
}

// ---- Malformed input --------------------------------------------------------------------

const char* kTag0 = R"({"id": 0, "corners": [[0,0.1,0],[0.1,0.1,0],[0.1,0,0],[0,0,0]]})";

std::string BoardWith(const std::string& tags, const std::string& extra = "") {
  return std::string(R"({"family": "tag36h11", "tag_size_m": 0.1, )") + extra + R"("tags": [)" +
         tags + "]}";
}

TEST(BoardMalformed, ValidFixtureParses) {
  EXPECT_EQ(ParseBoardJson(BoardWith(kTag0), "b.json").tags.size(), 1u);
}

TEST(BoardMalformed, TruncatedFile) {
  TempDir dir;
  const std::string path = dir.File("board.json");
  const std::string text = BoardWith(kTag0);
  WriteFileBytes(path, text.substr(0, text.size() / 2));
  ExpectContains(InputErrorOf([&] { ReadBoardJson(path); }), {path, "not valid JSON", "line 1"});
}

TEST(BoardMalformed, KeysAndTypes) {
  ExpectContains(
      InputErrorOf([&] { ParseBoardJson(R"({"family": "tag36h11", "tags": []})", "b.json"); }),
      {"b.json", "missing key 'tag_size_m'"});
  ExpectContains(
      InputErrorOf([&] { ParseBoardJson(BoardWith(kTag0, R"("tag_size": 0.1, )"), "b.json"); }),
      {"b.json", "unknown key 'tag_size'", "allowed"});
  ExpectContains(
      InputErrorOf([&] { ParseBoardJson(BoardWith(kTag0, R"("grid": {"rows": 1}, )"), "b.json"); }),
      {"b.json", "exactly one of", "both"});
  ExpectContains(InputErrorOf([&] {
                   ParseBoardJson(R"({"family": "tag36h11", "tag_size_m": "big", "tags": []})",
                                  "b.json");
                 }),
                 {"b.json", "'tag_size_m' must be a number"});
  ExpectContains(InputErrorOf([&] {
                   ParseBoardJson(BoardWith(R"({"id": 0, "corners": [[0,0,0],[1,0,0],[1,1,0]]})"),
                                  "b.json");
                 }),
                 {"b.json", "'tags[0].corners' must be 4 corners"});
  ExpectContains(
      InputErrorOf([&] {
        ParseBoardJson(
            BoardWith(R"({"id": 0, "corners": [[0,0.1,0],[0.1,"x",0],[0.1,0,0],[0,0,0]]})"),
            "b.json");
      }),
      {"b.json", "'tags[0].corners[1][1]' must be a number"});
  ExpectContains(
      InputErrorOf([&] { ParseBoardJson(BoardWith(R"({"id": 1.5, "corners": []})"), "b.json"); }),
      {"'tags[0].id' must be an integer"});
  ExpectContains(InputErrorOf([&] {
                   ParseBoardJson(R"({"family": "tag36h11", "tag_size_m": 0.1,
                                      "grid": {"rows": 0, "cols": 2, "spacing_m": 0.01}})",
                                  "b.json");
                 }),
                 {"b.json", "'grid'", "must be positive"});
}

// "up": the board-frame direction that points up where the board is mounted level.
TEST(Board, UpDirectionParsesNormalisedAndRoundTrips) {
  const Board b = ParseBoardJson(BoardWith(kTag0, R"("up": [0, -2, 0], )"), "b.json");
  ASSERT_TRUE(b.up_in_board.has_value());
  EXPECT_NEAR((*b.up_in_board - Eigen::Vector3d(0, -1, 0)).norm(), 0.0, 1e-15);
  EXPECT_FALSE(ParseBoardJson(BoardWith(kTag0), "b.json").up_in_board.has_value());
  testing::TempDir dir;
  WriteBoardJson(dir.File("b.json"), b);
  const Board back = ReadBoardJson(dir.File("b.json"));
  ASSERT_TRUE(back.up_in_board.has_value());
  EXPECT_EQ(*back.up_in_board, *b.up_in_board);
  ExpectContains(InputErrorOf([&] { ParseBoardJson(BoardWith(kTag0, R"("up": [0, 0, 0], )"), "b.json"); }),
                 {"b.json", "'up'", "non-zero"});
  ExpectContains(InputErrorOf([&] { ParseBoardJson(BoardWith(kTag0, R"("up": [0, 1], )"), "b.json"); }),
                 {"b.json", "'up' must be [x, y, z]"});
  ExpectContains(InputErrorOf([&] { ParseBoardJson(BoardWith(kTag0, R"("up": [0, "y", 0], )"), "b.json"); }),
                 {"b.json", "up[1]"});
}

TEST(BoardMalformed, GeometryErrorsNameTheTag) {
  // Duplicate id.
  ExpectContains(
      InputErrorOf([&] { ParseBoardJson(BoardWith(std::string(kTag0) + "," + kTag0), "b.json"); }),
      {"b.json", "tags[1] (id 0)", "duplicate id"});
  // Millimetres instead of metres.
  ExpectContains(
      InputErrorOf([&] {
        ParseBoardJson(
            BoardWith(R"({"id": 3, "corners": [[0,100,0],[100,100,0],[100,0,0],[0,0,0]]})"),
            "b.json");
      }),
      {"b.json", "tags[0] (id 3)", "metres?"});
  // Corners in Z order (0, 1, 3, 2) instead of around the tag.
  ExpectContains(
      InputErrorOf([&] {
        ParseBoardJson(
            BoardWith(R"({"id": 0, "corners": [[0,0.1,0],[0.1,0.1,0],[0,0,0],[0.1,0,0]]})"),
            "b.json");
      }),
      {"b.json", "tags[0] (id 0)", "corners 1→2"});
  // Not planar: a fold of 5 mm.
  ExpectContains(
      InputErrorOf([&] {
        ParseBoardJson(
            BoardWith(R"({"id": 0, "corners": [[0,0.1,0],[0.1,0.1,0],[0.1,0,0],[0,0,0.005]]})"),
            "b.json");
      }),
      {"b.json", "not coplanar"});
  ExpectContains(InputErrorOf([&] {
                   ParseBoardJson(R"({"family": "tag37h11", "tag_size_m": 0.1, "tags": [)" +
                                      std::string(kTag0) + "]}",
                                  "b.json");
                 }),
                 {"b.json", "family 'tag37h11'", "tag36h11"});
}

}  // namespace
}  // namespace vipcap
