// What every fuzz target shares: a private scratch directory for the files a reader reads, and
// the rule for what counts as a finding.
//
// A reader may refuse its input only with the errors hgg documents (DataError naming the file,
// std::invalid_argument naming the key); anything else escaping it (a crash, a sanitizer report,
// std::bad_alloc, a library's own exception, a hang) is a bug that libFuzzer reports.
#pragma once

#include <fmt/format.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "hgg/io.h"

namespace hgg_fuzz {

namespace fs = std::filesystem;

// A directory of this process's own under $TMPDIR, removed at exit.
inline const fs::path& scratch() {
  static const fs::path dir = [] {
    std::string pattern = (fs::temp_directory_path() / "hgg-fuzz-XXXXXX").string();
    if (!mkdtemp(pattern.data())) std::abort();
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(scratch(), ec);
    });
    return fs::path(pattern);
  }();
  return dir;
}

inline void write_file(const fs::path& file, std::string_view content) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  if (!out) std::abort();  // the scratch directory itself failed: not a finding
}

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// `frames` lines of `joints` x y z (metres, a plausible standing body swaying a little), each
// line led by its frame number (1-based) when `numbered`: fixed valid files beside the fuzzed one.
inline std::string frames_text(int joints, int frames, bool numbered) {
  std::string text;
  for (int frame = 1; frame <= frames; ++frame) {
    if (numbered) text += fmt::format("{} ", frame);
    for (int j = 0; j < joints; ++j)
      text += fmt::format("{:.3f} {:.3f} {:.3f} ", 0.05 * (j % 5) + 0.002 * frame, 0.08 * j,
                          2.0 + 0.01 * (j % 3));
    text += '\n';
  }
  return text;
}

// Runs `f`, accepting the documented refusals; everything else propagates to libFuzzer.
template <class F>
void expect_clean(F&& f) {
  try {
    f();
  } catch (const hgg::DataError&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace hgg_fuzz
