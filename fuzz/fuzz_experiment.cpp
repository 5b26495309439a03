// An experiment file (JSON: methods, conditions, overrides, selections), parsed and validated
// as `hgg experiment FILE` does before it plans any job.
#include "fuzz_support.h"
#include "hgg/experiment.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "experiment.json";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_experiment(file); });
  return 0;
}
