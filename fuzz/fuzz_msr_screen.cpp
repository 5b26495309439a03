// MSRAction3D screen-coordinate file (screen_coordinates/aXX_sYY_eZZ_skeleton.txt, "u v d c").
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = hgg_fuzz::scratch() / "msr-screen";
  hgg_fuzz::write_file(dir / "a01_s01_e01_skeleton.txt", hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_msr(dir, hgg::MsrVariant::screen); });
  return 0;
}
