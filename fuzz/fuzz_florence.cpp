// Florence3D's one file (video id, actor id, action id, then x y z of 15 joints per line).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "florence" / "Florence_dataset_WorldCoordinates.txt";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_florence(file); });
  return 0;
}
