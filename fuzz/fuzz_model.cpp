// A model file's raw bytes, as `hgg predict` and Python's load_model read them: the header, the
// version, the checksum and then (rarely reached by mutation) the payload.
#include "fuzz_support.h"
#include "hgg/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = hgg_fuzz::scratch() / "model.hgg";
  hgg_fuzz::write_file(file, hgg_fuzz::as_text(data, size));
  hgg_fuzz::expect_clean([&] { (void)hgg::load_model(file); });
  return 0;
}
