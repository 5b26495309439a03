// A --set value ("section.key=value", the value JSON when it parses as JSON), over each
// architecture's defaults and the baselines' parameters.
#include "fuzz_support.h"
#include "hgg/config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string assignment(hgg_fuzz::as_text(data, size));
  for (const auto arch :
       {hgg::Architecture::gg, hgg::Architecture::som, hgg::Architecture::pyramid})
    hgg_fuzz::expect_clean([&] {
      hgg::validate(hgg::apply_override(hgg::paper_params("msr", "all", arch), assignment));
    });
  hgg_fuzz::expect_clean([&] { (void)hgg::apply_override(hgg::BaselineParams{}, assignment); });
  hgg_fuzz::expect_clean([&] { (void)hgg::override_section(assignment); });
  return 0;
}
