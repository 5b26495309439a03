// The model file: one versioned, checksummed file holding everything a prediction needs.
//
// Layout: "HGGMODEL" (8 bytes), format version (u32 LE), 0 (u32), payload size (u64 LE), the
// payload (CBOR: parameters, topology, classes, preprocessing statistics, K_max, both maps and
// the labeller; arrays as little-endian binary), FNV-1a 64 checksum of the payload (u64 LE).
// The encoding is canonical (sorted keys, no timestamps), so the same model gives the same bytes.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "hgg/io.h"
#include "hgg/pipeline.h"

namespace hgg {

inline constexpr unsigned kModelFormatVersion = 1;

// Extra facts a model carries for people (dataset, subset, split); not used by predict.
struct ModelInfo {
  std::string dataset, subset, protocol;
  std::string split_file;
  std::uint64_t split_seed = 0;
  int fold = 0;
  std::vector<std::string> test_ids;  // the held-out sequences of that fold, for `hgg eval`
};

std::string serialise_model(const Model& model, const ModelInfo& info = {});
// Throws DataError(source, ...) for a wrong magic, an unsupported version, a truncated or
// corrupted payload, or contents that do not fit together.
Model deserialise_model(const std::string& bytes, const std::string& source,
                        ModelInfo* info = nullptr);

// Atomic: a temporary file in the same directory, then a rename (Replace::yes) or a link that
// fails if `file` exists (Replace::no: write_file_atomically).
void save_model(const Model& model, const std::filesystem::path& file, const ModelInfo& info = {},
                Replace replace = Replace::yes);
Model load_model(const std::filesystem::path& file, ModelInfo* info = nullptr);

}  // namespace hgg
