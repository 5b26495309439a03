// A --config file: JSON applied over each architecture's defaults and over the baselines'
// parameters, then validated as training would.
#include "fuzz_support.h"
#include "hgg/config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "config.json";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] {
    const nlohmann::json config = hgg::read_json_file(file);
    for (const auto arch :
         {hgg::Architecture::gg, hgg::Architecture::som, hgg::Architecture::pyramid})
      hgg_fuzz::expect_clean(
          [&] { hgg::validate(hgg::apply_config(hgg::paper_params("msr", "AS1", arch), config)); });
    hgg_fuzz::expect_clean([&] { (void)hgg::apply_config(hgg::BaselineParams{}, config); });
  });
  return 0;
}
