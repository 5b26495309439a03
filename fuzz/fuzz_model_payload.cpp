// A model file's CBOR payload behind a valid header and checksum, so that every mutation reaches
// the payload's parser and the checks of its contents (shapes, finite values, parameters).
#include "fuzz_support.h"
#include "hgg/model_io.h"

namespace {
void put(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out += static_cast<char>((v >> (8 * i)) & 0xff);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The layout of model_io.h: magic, version, 0, payload size, payload, FNV-1a 64 of the payload.
  std::string bytes = "HGGMODEL";
  put(bytes, hgg::kModelFormatVersion, 4);
  put(bytes, 0, 4);
  put(bytes, size, 8);
  bytes.append(hgg_fuzz::as_text(data, size));
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= data[i];
    h *= 0x100000001b3ull;
  }
  put(bytes, h, 8);
  hgg::ModelInfo info;
  hgg_fuzz::expect_clean([&] {
    const hgg::Model model = hgg::deserialise_model(bytes, "payload", &info);
    // A model that loads must predict: its parts fit together, whatever the file said.
    const int joints = model.topology.joint_count();
    hgg::Frames frames(6, 3 * joints);
    for (int t = 0; t < 6; ++t)
      for (int j = 0; j < joints; ++j)
        for (int c = 0; c < 3; ++c)
          frames(t, 3 * j + c) = c == 2 ? 2.0 : 0.05 * (j % 5) + 0.002 * t + 0.08 * j * (c == 1);
    const hgg::Prediction p = model.predict(frames);
    if (p.label < 0 && !model.class_labels.empty()) std::abort();
  });
  return 0;
}
