#include "io_text.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "hgg/io.h"

namespace hgg {

DataError::DataError(std::string file, int line, const std::string& message)
    : std::runtime_error(line > 0 ? fmt::format("{}:{}: {}", file, line, message)
                                  : fmt::format("{}: {}", file, message)),
      file_(std::move(file)),
      line_(line) {}

namespace detail {

std::string read_text_file(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) throw DataError(file.string(), 0, "file does not exist");
  if (std::filesystem::is_directory(file, ec))
    throw DataError(file.string(), 0, "is a directory, expected a file");
  // Regular files only: a FIFO once blocked for ever, /dev/zero grew until bad_alloc.
  if (!std::filesystem::is_regular_file(file, ec))
    throw DataError(file.string(), 0, "not a regular file (a device, FIFO or socket)");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw DataError(file.string(), 0, "cannot be opened for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw DataError(file.string(), 0, "read error");
  return std::move(buffer).str();
}

bool LineCursor::next(std::string_view& line) {
  if (pos_ >= text_.size()) return false;
  std::size_t end = text_.find('\n', pos_);
  if (end == std::string_view::npos) end = text_.size();
  line = text_.substr(pos_, end - pos_);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  pos_ = end + 1;
  ++line_number_;
  return true;
}

void split_fields(std::string_view line, std::vector<std::string_view>& out,
                  std::string_view extra) {
  out.clear();
  auto is_sep = [&](char c) {
    return c == ' ' || c == '\t' || c == '\r' || extra.find(c) != std::string_view::npos;
  };
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_sep(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_sep(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

bool is_blank(std::string_view s) { return trim(s).empty(); }

double parse_double(std::string_view token, const std::string& file, int line) {
  std::string_view t = token;
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  double value = 0;
  auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (ec == std::errc::result_out_of_range) {
    // Too large (becomes +-inf, which cleaning reports) or too small (becomes 0 or subnormal):
    // strtod gives the IEEE answer either way.
    return std::strtod(std::string(t).c_str(), nullptr);
  }
  if (ec != std::errc() || ptr != t.data() + t.size() || t.empty())
    throw DataError(file, line, fmt::format("'{}' is not a number", token));
  return value;
}

long parse_integer(std::string_view token, const std::string& file, int line) {
  long value = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec != std::errc() || ptr != token.data() + token.size() || token.empty())
    throw DataError(file, line, fmt::format("'{}' is not an integer", token));
  return value;
}

int parse_int_in(std::string_view token, int lo, int hi, const std::string& file, int line,
                 std::string_view what) {
  long value = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec == std::errc::result_out_of_range || (ec == std::errc() && (value < lo || value > hi)))
    throw DataError(file, line, fmt::format("{} {} is outside {}..{}", what, token, lo, hi));
  if (ec != std::errc() || ptr != token.data() + token.size() || token.empty())
    throw DataError(file, line, fmt::format("{} '{}' is not an integer", what, token));
  return static_cast<int>(value);
}

NumericTable parse_numeric_table(std::string_view text, const std::string& file, int cols,
                                 std::string_view layout, std::string_view extra_separators) {
  NumericTable table;
  table.values.reserve(text.size() / 8);
  LineCursor cursor(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  while (cursor.next(line)) {
    split_fields(line, fields, extra_separators);
    if (fields.empty()) continue;
    if (static_cast<int>(fields.size()) != cols)
      throw DataError(file, cursor.line_number(),
                      fmt::format("{} columns, expected {} ({})", fields.size(), cols, layout));
    for (auto f : fields) table.values.push_back(parse_double(f, file, cursor.line_number()));
    table.line_of_row.push_back(cursor.line_number());
  }
  if (table.line_of_row.empty()) throw DataError(file, 0, "empty file: no data rows");
  return table;
}

std::size_t invalid_utf8_at(std::string_view text) {
  const auto* b = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  for (std::size_t i = 0; i < n;) {
    const unsigned c = b[i];
    if (c < 0x80) {
      ++i;
      continue;
    }
    // The length of the sequence and the range of its second byte (RFC 3629's table), which
    // excludes overlong forms, surrogates and code points past U+10FFFF.
    std::size_t len = 0;
    unsigned lo = 0x80, hi = 0xbf;
    if (c >= 0xc2 && c <= 0xdf)
      len = 2;
    else if (c == 0xe0)
      len = 3, lo = 0xa0;
    else if (c >= 0xe1 && c <= 0xec)
      len = 3;
    else if (c == 0xed)
      len = 3, hi = 0x9f;
    else if (c >= 0xee && c <= 0xef)
      len = 3;
    else if (c == 0xf0)
      len = 4, lo = 0x90;
    else if (c >= 0xf1 && c <= 0xf3)
      len = 4;
    else if (c == 0xf4)
      len = 4, hi = 0x8f;
    else
      return i;
    if (i + len > n || b[i + 1] < lo || b[i + 1] > hi) return i;
    for (std::size_t k = 2; k < len; ++k)
      if (b[i + k] < 0x80 || b[i + k] > 0xbf) return i;
    i += len;
  }
  return std::string_view::npos;
}

void require_utf8(std::string_view text, const std::string& file) {
  const std::size_t at = invalid_utf8_at(text);
  if (at == std::string_view::npos) return;
  const int line = 1 + static_cast<int>(std::count(
                           text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  throw DataError(
      file, line,
      fmt::format("not UTF-8 text (byte 0x{:02x})", static_cast<unsigned char>(text[at])));
}

}  // namespace detail
}  // namespace hgg
