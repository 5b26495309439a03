// One sequence file: the generic format's (3 x 20 numbers per frame) and an MSR real-world file
// read alone (read_msr_sequence, as `hgg predict` reads one).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "a02_s03_e01_skeleton3D.txt";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_frames_file(file, 20, 0.001); });
  hgg_fuzz::expect_clean([&] { (void)hgg::read_msr_sequence(file); });
  return 0;
}
