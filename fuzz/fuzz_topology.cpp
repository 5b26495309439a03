// A topology file (JSON: joints, body parts, links, root, units).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "topology.json";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_topology(file); });
  return 0;
}
