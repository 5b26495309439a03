// A UTKinect joints file (frame number, then x y z of 20 joints per line) under a fixed, valid
// label file whose two actions span frames 1-3 and 4-6.
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = hgg_fuzz::scratch() / "utkinect";
  static const bool labelled = [&] {
    hgg_fuzz::write_file(dir / "actionLabel.txt", "s01_e01\nwalk: 1 3\nsitDown: 4 6\n");
    return true;
  }();
  (void)labelled;
  hgg_fuzz::write_file(dir / "joints" / "joints_s01_e01.txt", hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::read_utkinect(dir); });
  return 0;
}
