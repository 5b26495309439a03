// The generic format's manifest.csv, over a fixed topology (UTKinect's 20 joints), classes.txt
// and two sequence files a.txt and b.txt (docs/DATA_FORMAT.md).
#include <nlohmann/json.hpp>

#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = hgg_fuzz::scratch() / "generic";
  static const bool fixed = [&] {
    // Compact: read_generic reads it on every execution.
    hgg_fuzz::write_file(dir / "topology.json",
                         hgg::topology_to_json(hgg::utkinect_topology()).dump());
    hgg_fuzz::write_file(dir / "classes.txt", "wave\nclap\n");
    hgg_fuzz::write_file(dir / "a.txt", hgg_fuzz::frames_text(20, 6, false));
    hgg_fuzz::write_file(dir / "b.txt", hgg_fuzz::frames_text(20, 3, false));
    return true;
  }();
  (void)fixed;
  hgg_fuzz::write_file(dir / "manifest.csv", hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_generic(dir); });
  return 0;
}
