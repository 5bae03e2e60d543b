#include "datasets/formats/board.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

using nlohmann::json;

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out;
}

void RejectUnknownKeys(const json& obj, const std::vector<std::string>& allowed,
                       const std::string& path, const std::string& where) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end()) {
      throw InputError(path, "unknown key '", where.empty() ? "" : where + ".", it.key(),
                       "' (allowed: ", Join(allowed), ")");
    }
  }
}

const json& Require(const json& obj, const std::string& key, const std::string& path,
                    const std::string& where) {
  auto it = obj.find(key);
  if (it == obj.end()) {
    throw InputError(path, "missing key '", where.empty() ? "" : where + ".", key, "'");
  }
  return *it;
}

double GetNumber(const json& v, const std::string& path, const std::string& key) {
  if (!v.is_number())
    throw InputError(path, "key '", key, "' must be a number, got ", v.type_name());
  return v.get<double>();
}

int GetInt(const json& v, const std::string& path, const std::string& key) {
  if (!v.is_number_integer()) {
    throw InputError(path, "key '", key, "' must be an integer, got ", v.type_name());
  }
  return v.get<int>();
}

// Tag-frame object points, libapriltag's order (x right, y down, z into the tag).
std::array<Eigen::Vector3d, 4> TagObjectPoints(double size) {
  const double h = size / 2;
  return {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0),
          Eigen::Vector3d(-h, -h, 0)};
}

}  // namespace


const BoardTag* Board::Find(int id) const {
  for (const BoardTag& t : tags) {
    if (t.id == id) return &t;
  }
  return nullptr;
}

bool Board::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  const auto& families = KnownAprilTagFamilies();
  if (std::find(families.begin(), families.end(), family) == families.end()) {
    return fail(
        StrCat("family '", family, "' is not a libapriltag family (known: ", Join(families), ")"));
  }
  if (!(tag_size_m > 0.0) || !std::isfinite(tag_size_m)) {
    return fail(StrCat("tag_size_m = ", tag_size_m, " must be a positive length in metres"));
  }
  if (tags.empty()) return fail("the board has no tags");
  std::set<int> ids;
  for (size_t t = 0; t < tags.size(); ++t) {
    const BoardTag& tag = tags[t];
    const std::string where = StrCat("tags[", t, "] (id ", tag.id, ")");
    if (tag.id < 0) return fail(StrCat(where, ": negative id"));
    if (!ids.insert(tag.id).second) return fail(StrCat(where, ": duplicate id"));
    for (const Eigen::Vector3d& c : tag.corners_in_board) {
      if (!c.allFinite()) return fail(StrCat(where, ": non-finite corner"));
    }
    const double tolerance = 0.05 * tag_size_m + 1e-3;
    for (int i = 0; i < 4; ++i) {
      const double side = (tag.corners_in_board[(i + 1) % 4] - tag.corners_in_board[i]).norm();
      if (std::abs(side - tag_size_m) > tolerance) {
        return fail(StrCat(where, ": corners ", i, "→", (i + 1) % 4, " are ", side,
                           " m apart, expected the tag size ", tag_size_m,
                           " m (metres? corners in libapriltag's order?)"));
      }
    }
    for (int i = 0; i < 2; ++i) {
      const double diagonal = (tag.corners_in_board[i + 2] - tag.corners_in_board[i]).norm();
      if (std::abs(diagonal - std::sqrt(2.0) * tag_size_m) > tolerance) {
        return fail(StrCat(where, ": diagonal ", i, "→", i + 2, " is ", diagonal,
                           " m, not that of a square of side ", tag_size_m, " m"));
      }
    }
    // Planarity: distance of corner 3 from the plane of corners 0, 1, 2.
    const Eigen::Vector3d n = (tag.corners_in_board[1] - tag.corners_in_board[0])
                                  .cross(tag.corners_in_board[2] - tag.corners_in_board[0])
                                  .normalized();
    const double off = std::abs(n.dot(tag.corners_in_board[3] - tag.corners_in_board[0]));
    if (off > 1e-3) {
      return fail(StrCat(where, ": corners are not coplanar (", off, " m off the plane)"));
    }
  }
  return true;
}

bool BoardGrid::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (rows <= 0 || cols <= 0) return fail(StrCat("grid ", rows, "×", cols, " must be positive"));
  if (!(tag_size_m > 0.0) || !std::isfinite(tag_size_m)) {
    return fail(StrCat("tag_size_m = ", tag_size_m, " must be positive"));
  }
  if (!(spacing_m >= 0.0) || !std::isfinite(spacing_m)) {
    return fail(StrCat("spacing_m = ", spacing_m, " must be ≥ 0"));
  }
  if (first_id < 0) return fail(StrCat("first_id = ", first_id, " must be ≥ 0"));
  return true;
}

Board MakeGridBoard(const BoardGrid& grid, const std::string& family) {
  std::string problem;
  VIPCAP_CHECK(grid.Check(&problem), "invalid board grid: ", problem);
  Board board;
  board.family = family;
  board.tag_size_m = grid.tag_size_m;
  const double pitch = grid.tag_size_m + grid.spacing_m;
  const auto object = TagObjectPoints(grid.tag_size_m);
  for (int r = 0; r < grid.rows; ++r) {
    for (int c = 0; c < grid.cols; ++c) {
      BoardTag tag;
      tag.id = grid.first_id + r * grid.cols + c;
      const Eigen::Vector3d centre((c + 0.5) * pitch - 0.5 * grid.spacing_m,
                                   (r + 0.5) * pitch - 0.5 * grid.spacing_m, 0.0);
      for (int i = 0; i < 4; ++i) tag.corners_in_board[i] = centre + object[i];
      board.tags.push_back(tag);
    }
  }
  return board;
}

// "up": [x, y, z], a non-zero direction in the board frame (normalised here).
Eigen::Vector3d ParseUp(const json& up, const std::string& path) {
  if (!up.is_array() || up.size() != 3) throw InputError(path, "key 'up' must be [x, y, z]");
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) v[k] = GetNumber(up[k], path, StrCat("up[", k, "]"));
  if (!(v.norm() > 1e-9)) throw InputError(path, "key 'up' must be a non-zero direction");
  return v.normalized();
}

Board ParseBoardJson(const std::string& text, const std::string& path) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, "not valid JSON (truncated file?): ", e.what());
  }
  if (!doc.is_object()) throw InputError(path, "top level must be a JSON object");
  RejectUnknownKeys(doc, {"format", "family", "tag_size_m", "tags", "grid", "up"}, path, "");
  if (doc.contains("format")) {
    if (!doc["format"].is_string() || doc["format"].get<std::string>() != "vipcap-board") {
      throw InputError(path, "key 'format' must be \"vipcap-board\"");
    }
  }
  Board board;
  const json& family = Require(doc, "family", path, "");
  if (!family.is_string()) throw InputError(path, "key 'family' must be a string");
  board.family = family.get<std::string>();
  board.tag_size_m = GetNumber(Require(doc, "tag_size_m", path, ""), path, "tag_size_m");
  const bool has_tags = doc.contains("tags"), has_grid = doc.contains("grid");
  if (has_tags == has_grid) {
    throw InputError(path,
                     "exactly one of the keys 'tags' (explicit corners) and 'grid' is "
                     "required, found ",
                     has_tags ? "both" : "neither");
  }
  if (has_grid) {
    const json& g = doc["grid"];
    if (!g.is_object()) throw InputError(path, "key 'grid' must be an object");
    RejectUnknownKeys(g, {"rows", "cols", "spacing_m", "first_id"}, path, "grid");
    BoardGrid grid;
    grid.rows = GetInt(Require(g, "rows", path, "grid"), path, "grid.rows");
    grid.cols = GetInt(Require(g, "cols", path, "grid"), path, "grid.cols");
    grid.spacing_m = GetNumber(Require(g, "spacing_m", path, "grid"), path, "grid.spacing_m");
    grid.first_id = g.contains("first_id") ? GetInt(g["first_id"], path, "grid.first_id") : 0;
    grid.tag_size_m = board.tag_size_m;
    std::string problem;
    if (!grid.Check(&problem)) throw InputError(path, "key 'grid': ", problem);
    board = MakeGridBoard(grid, board.family);
  } else {
    const json& tags = doc["tags"];
    if (!tags.is_array()) throw InputError(path, "key 'tags' must be an array");
    for (size_t t = 0; t < tags.size(); ++t) {
      const std::string key = StrCat("tags[", t, "]");
      const json& tag = tags[t];
      if (!tag.is_object()) throw InputError(path, "key '", key, "' must be an object");
      RejectUnknownKeys(tag, {"id", "corners"}, path, key);
      BoardTag out;
      out.id = GetInt(Require(tag, "id", path, key), path, key + ".id");
      const json& corners = Require(tag, "corners", path, key);
      if (!corners.is_array() || corners.size() != 4) {
        throw InputError(path, "key '", key, ".corners' must be 4 corners [[x, y, z] × 4]");
      }
      for (int i = 0; i < 4; ++i) {
        const std::string ckey = StrCat(key, ".corners[", i, "]");
        if (!corners[i].is_array() || corners[i].size() != 3) {
          throw InputError(path, "key '", ckey, "' must be [x, y, z] (m)");
        }
        for (int k = 0; k < 3; ++k) {
          out.corners_in_board[i][k] = GetNumber(corners[i][k], path, StrCat(ckey, "[", k, "]"));
        }
      }
      board.tags.push_back(out);
    }
  }
  if (doc.contains("up")) board.up_in_board = ParseUp(doc["up"], path);
  std::string problem;
  if (!board.Check(&problem)) throw InputError(path, problem);
  return board;
}

Board ReadBoardJson(const std::string& path) { return ParseBoardJson(ReadFileText(path), path); }

void WriteBoardJson(const std::string& path, const Board& board) {
  std::string problem;
  VIPCAP_CHECK(board.Check(&problem), "invalid board: ", problem);
  json doc;
  doc["format"] = "vipcap-board";
  doc["family"] = board.family;
  doc["tag_size_m"] = board.tag_size_m;
  doc["tags"] = json::array();
  for (const BoardTag& tag : board.tags) {
    json corners = json::array();
    for (const Eigen::Vector3d& c : tag.corners_in_board)
      corners.push_back(json::array({c.x(), c.y(), c.z()}));
    json entry = json::object();
    entry["id"] = tag.id;
    entry["corners"] = std::move(corners);
    doc["tags"].push_back(std::move(entry));
  }
  if (board.up_in_board) {
    const Eigen::Vector3d& u = *board.up_in_board;
    doc["up"] = json::array({u.x(), u.y(), u.z()});
  }
  WriteTextAtomically(path, doc.dump(1) + "\n");
}

}  // namespace vipcap
