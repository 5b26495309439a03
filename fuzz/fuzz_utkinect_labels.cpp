// A UTKinect label file (sXX_eYY headers, then "action: start end" lines) over fixed, valid
// joints files for recordings s01_e01 and s01_e02 (frames 1-8 each).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = hgg_fuzz::scratch() / "utkinect";
  static const bool joints = [&] {
    for (const char* name : {"joints_s01_e01.txt", "joints_s01_e02.txt"})
      hgg_fuzz::write_file(dir / "joints" / name, hgg_fuzz::frames_text(20, 8, true));
    return true;
  }();
  (void)joints;
  hgg_fuzz::write_file(dir / "actionLabel.txt", hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_utkinect(dir); });
  return 0;
}
