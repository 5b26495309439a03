// MSRAction3D real-world skeleton file (aXX_sYY_eZZ_skeleton3D.txt, "x y z c" per joint row),
// read through read_msr so that the directory scan and the cleaning run too.
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = hgg_fuzz::scratch() / "msr";
  hgg_fuzz::write_file(dir / "a01_s01_e01_skeleton3D.txt", hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_msr(dir, hgg::MsrVariant::real_world); });
  return 0;
}
