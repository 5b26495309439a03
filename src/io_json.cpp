// JSON files and text, parsed one way: the depth checked first, the error located by line.
#include <fmt/format.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
using nlohmann::json;

namespace {

int line_of_offset(const std::string& text, std::size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + offset, '\n'));
}

// The first place where arrays and objects nest deeper than kMaxJsonDepth (outside strings), or
// npos. Checked before parsing: the parser itself recurses once per level.
std::size_t too_deep_at(const std::string& text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) return i;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return std::string::npos;
}

}  // namespace

json parse_json_text(const std::string& text, const std::string& source) {
  if (const std::size_t at = too_deep_at(text); at != std::string::npos)
    throw DataError(source, line_of_offset(text, at),
                    fmt::format("JSON nested more than {} levels deep", kMaxJsonDepth));
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw DataError(source, line_of_offset(text, e.byte),
                    fmt::format("invalid JSON: {}", e.what()));
  } catch (const json::exception& e) {  // e.g. a number past double's range (1e309)
    throw DataError(source, 0, fmt::format("invalid JSON: {}", e.what()));
  }
}

json read_json_file(const std::filesystem::path& file) {
  return parse_json_text(detail::read_text_file(file), file.string());
}

}  // namespace hgg
