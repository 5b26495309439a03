// Reading and writing datasets, topologies, splits, arrays and JSON: the IO layer (hgg_io, with
// model_io.h and config.h). The algorithms (hgg_core) never touch files; only this layer and the
// experiments above it do (the check_layers test enforces it).
#pragma once

#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/skeleton.h"

namespace hgg {

// Bad input data. what() reads "FILE:LINE: message" (or "FILE: message" when no line applies).
class DataError : public std::runtime_error {
 public:
  DataError(std::string file, int line, const std::string& message);
  const std::string& file() const { return file_; }
  int line() const { return line_; }  // 1-based; 0 when the problem is not on one line

 private:
  std::string file_;
  int line_;
};

// JSON files, read one way everywhere (topologies, splits, experiments, configs, results).
// Throws DataError naming `file` when it cannot be read, holds no valid JSON (with the line of
// the error), or nests arrays and objects deeper than kMaxJsonDepth (no hgg file comes near it;
// a deeper document would exhaust the stack of the JSON library).
inline constexpr int kMaxJsonDepth = 256;
nlohmann::json read_json_file(const std::filesystem::path& file);
// The same for JSON text from elsewhere (a --set value, a string argument); `source` names it.
nlohmann::json parse_json_text(const std::string& text, const std::string& source);

// Built-in topologies of the supported datasets (docs/PROTOCOLS.md §4).
Topology msr_topology();         // real-world coordinates, metres
Topology msr_screen_topology();  // screen variant: pixels and depth units, not metric
Topology utkinect_topology();
Topology florence_topology();  // millimetres in the file, metres after loading

// Topology as JSON (the generic format's topology file; docs/DATA_FORMAT.md). Joint references
// in the file are joint names.
Topology read_topology(const std::filesystem::path& file);
void write_topology(const Topology& topology, const std::filesystem::path& file);
// The same as JSON values; `source` names the origin in error messages.
nlohmann::json topology_to_json(const Topology& topology);
Topology topology_from_json(const nlohmann::json& doc, const std::string& source);
std::string topology_json(const Topology& topology);  // pretty-printed text

// Dataset readers. Each reads raw files, converts to metres, cleans (CleanParams defaults) and
// records everything it dropped or found unusual in Dataset::drops.
enum class MsrVariant { real_world, screen };
Dataset read_msr(const std::filesystem::path& dir, MsrVariant variant = MsrVariant::real_world,
                 const CleanParams& clean = {});
// The sequence names of meta/files_used_in_cvpr12_paper.txt under an MSR directory.
std::vector<std::string> read_msr_cvpr12_list(const std::filesystem::path& dir);

// `label_file` is a file name inside `dir` or a path: "actionLabel.txt" (the original, default)
// or "actionLabel_modified.txt" (the corrected copy).
Dataset read_utkinect(const std::filesystem::path& dir,
                      const std::string& label_file = "actionLabel.txt",
                      const CleanParams& clean = {});

// UTKinect's recordings whole, for online recognition: each joints file's rows (the first row
// of a repeated frame number kept, as read_utkinect keeps it), and where the label file puts
// each labelled action (the rows whose frame numbers lie in its range; an unlabelled action,
// s10_e02 carry, is left out: its frames count as no action). Throws DataError as read_utkinect.
std::vector<Recording> read_utkinect_recordings(const std::filesystem::path& dir,
                                                const std::string& label_file = "actionLabel.txt");
// One UTKinect joints file (or any file of that layout: a frame number, then x y z of the 20
// joints in metres, per line; frame numbers never decreasing): its frames and their numbers,
// the later rows of a repeated number left out. Throws DataError naming the file and line.
std::pair<Frames, std::vector<int>> read_utkinect_recording(const std::filesystem::path& file);

// `dir` holds Florence_dataset_WorldCoordinates*.txt, or `dir` is that file itself.
Dataset read_florence(const std::filesystem::path& dir, const CleanParams& clean = {});

// Generic format: a directory with topology.json, manifest.csv, optional classes.txt, and one
// text file per sequence (docs/DATA_FORMAT.md).
Dataset read_generic(const std::filesystem::path& dir, const CleanParams& clean = {});
// Writes `dataset` in the generic format into `dir`, which must not exist or be empty.
// Coordinates are written in metres with round-trip precision, so read_generic gives back the
// same sequences. Writes into a temporary directory first: a failure leaves nothing behind.
void write_generic(const Dataset& dataset, const std::filesystem::path& dir);

// What to load: a dataset by name, from where, which part of it.
struct DatasetQuery {
  std::string name;            // "msr", "msr-screen", "utkinect", "florence" or "generic"
  std::filesystem::path root;  // the dataset's own directory, or one holding msr_action3d/,
                               // utkinect/ and florence3d/
  std::string subset = "all";  // as select_subset ("" or "all": everything; "cvpr12" reads the
                               // list from the MSR directory)
  std::string labels;          // UTKinect's label file ("": actionLabel.txt); ignored elsewhere
};
// Loads what `query` names. One struct rather than positional strings: a subset can never be
// taken for a label file. Throws DataError for bad files, std::invalid_argument for an unknown
// name or subset.
Dataset load_dataset(const DatasetQuery& query);
// Where the data is, in one place for the CLI, the experiments and the Python module: `given`
// (the --data flag, or data=; named `what` in messages) when not empty, else $HGG_DATA when set,
// else ../shared/datasets from the working directory, then beside the source tree. Throws
// std::invalid_argument naming the directory that does not exist, or listing every place it
// looked.
std::filesystem::path find_data_root(const std::string& given, const std::string& what = "--data");
// The directory load_dataset will read for `name` under `root`.
std::filesystem::path dataset_directory(const std::string& name, const std::filesystem::path& root);
std::vector<std::string> dataset_names();

// Whether a write may replace an existing file (write_file_atomically, below).
enum class Replace { yes, no };

// Splits as JSON files (format "hgg-split", version 1): dataset, subset, protocol, seed and the
// folds' train and test sequence ids. Written as write_file_atomically writes, `replace` with it.
void write_split(const Split& split, const std::filesystem::path& file,
                 Replace replace = Replace::yes);
Split read_split(const std::filesystem::path& file);

// One sequence file of the generic format (a frame per line, 3 * joints numbers), coordinates
// multiplied by metres_per_unit.
Frames read_frames_file(const std::filesystem::path& file, int joints,
                        double metres_per_unit = 1.0);
// One MSRAction3D real-world file (aXX_sYY_eZZ_skeleton3D.txt), cleaned.
Sequence read_msr_sequence(const std::filesystem::path& file,
                           std::vector<DropRecord>* drops = nullptr);

// The frames of a stream, one text line at a time (hgg stream): a line holds 3J numbers (x y z
// of each joint, a generic-format sequence file's line) or 1 + 3J (a frame number first, as in a
// UTKinect joints file), separated by blanks or commas; the first line with numbers decides which,
// for the whole stream. Coordinates are multiplied by metres_per_unit. NaN, infinities and
// sentinels are passed on (the recogniser drops those frames); a frame number repeating the
// previous line's is a repeated row, which loading drops too.
class FrameLineReader {
 public:
  FrameLineReader(std::string source, int joints, double metres_per_unit = 1.0);
  enum class Line { blank, frame, repeated };
  // Parses the next line of the stream (without its newline). Throws DataError(source, line)
  // for a token that is not a number or a count of numbers the stream's layout does not have.
  Line parse(std::string_view line, std::vector<double>& frame);
  bool numbered() const { return layout_ == 2; }  // frame numbers first
  long frame_number() const { return number_; }   // of the last frame parsed (numbered)
  int line_number() const { return line_; }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
  int joints_;
  double factor_;
  int layout_ = 0;  // 0 not known yet, 1 coordinates, 2 a frame number and coordinates
  int line_ = 0;
  long number_ = 0;
  bool any_number_ = false;
  std::vector<std::string_view> fields_;
};

// Arrays for people to look at. Row-major doubles.
// .npy: NumPy format 1.0, little-endian float64, C order.
void write_npy(const std::filesystem::path& file, const double* data, std::size_t rows,
               std::size_t cols);
struct NpyArray {
  std::vector<double> data;
  std::size_t rows = 0, cols = 0;
};
NpyArray read_npy(const std::filesystem::path& file);

// Writes `content` to `file` through a temporary file in the same directory and a rename, so a
// failed write never leaves a partial file or destroys an existing one. With
// replace = Replace::no the last step is a hard link that fails if `file` exists, so that of two
// writers racing for one new file exactly one succeeds and nothing is replaced (DataError for
// the other: "exists").
void write_file_atomically(const std::filesystem::path& file, const std::string& content,
                           Replace replace = Replace::yes);

}  // namespace hgg
