// Internal: fast line-oriented parsing of numeric text files with precise error locations.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace hgg::detail {

// Whole file as a string. Throws DataError if it cannot be opened or read.
std::string read_text_file(const std::filesystem::path& file);

// Iterates the lines of a text (LF or CRLF), numbering them from 1.
class LineCursor {
 public:
  explicit LineCursor(std::string_view text) : text_(text) {}
  // Next line without its terminator; false at the end of the text.
  bool next(std::string_view& line);
  int line_number() const { return line_number_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_number_ = 0;
};

// Temporary files and directories beside a target `file`: ".NAME.tmp-PID-RANDOM" in the same
// directory, so that the rename into place is atomic. The name carries the writer's process id,
// so that a later write to the same target can tell a temporary that a killed process left
// behind (its process is gone) from one that a running writer still fills.
std::filesystem::path temporary_beside(const std::filesystem::path& file);
// Removes every temporary beside `file` whose process no longer runs on this machine; what it
// cannot remove it leaves. Never throws.
void remove_stale_temporaries(const std::filesystem::path& file);

// Where `text` is not valid UTF-8 (overlong forms, surrogates and code points past U+10FFFF
// included): the offset of the first bad byte, or npos. Text that goes into JSON must be UTF-8:
// the JSON library refuses to write anything else.
std::size_t invalid_utf8_at(std::string_view text);
// Throws DataError(file, line of the bad byte) if `text` is not valid UTF-8.
void require_utf8(std::string_view text, const std::string& file);

// Splits on blanks (space, tab) and on the characters in `extra`.
void split_fields(std::string_view line, std::vector<std::string_view>& out,
                  std::string_view extra = "");
std::string_view trim(std::string_view s);
bool is_blank(std::string_view s);

// Parses a whole token as a number; throws DataError(file, line) naming the token otherwise.
// Accepts what strtod accepts in the C locale, including "nan" and "inf" (cleaning removes them).
double parse_double(std::string_view token, const std::string& file, int line);
long parse_integer(std::string_view token, const std::string& file, int line);
// parse_integer, and in [lo, hi]: otherwise DataError(file, line) naming `what` and the range.
int parse_int_in(std::string_view token, int lo, int hi, const std::string& file, int line,
                 std::string_view what);

// A table of numbers: every non-blank line holds exactly `cols` numbers.
struct NumericTable {
  std::vector<double> values;    // row-major
  std::vector<int> line_of_row;  // 1-based line number of each row
  std::size_t rows() const { return line_of_row.size(); }
};
// Throws DataError naming the file and line for a wrong column count or a non-numeric token,
// and for a file without any data ("empty file"). `layout` describes a row for messages.
NumericTable parse_numeric_table(std::string_view text, const std::string& file, int cols,
                                 std::string_view layout, std::string_view extra_separators = "");

}  // namespace hgg::detail
