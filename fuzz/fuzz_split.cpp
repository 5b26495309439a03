// A split file (JSON "hgg-split": dataset, subset, protocol, seed, folds of ids).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "split.json";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_split(file); });
  return 0;
}
