// Comma-separated name lists of the run configuration ("LHeel, RHeel", "left_shin,back").
#pragma once

#include <string>
#include <vector>

namespace vipcap {

// The names of a comma-separated list: spaces dropped, empty items skipped ("" → {}).
inline std::vector<std::string> SplitNameList(const std::string& list) {
  std::vector<std::string> names;
  std::string item;
  for (size_t i = 0; i <= list.size(); ++i) {
    if (i == list.size() || list[i] == ',') {
      if (!item.empty()) names.push_back(item);
      item.clear();
    } else if (list[i] != ' ') {
      item += list[i];
    }
  }
  return names;
}

}  // namespace vipcap
