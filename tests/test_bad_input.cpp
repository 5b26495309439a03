// Every kind of bad input gets a DataError naming the file (and line) and what is wrong.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hgg/io.h"
#include "test_support.h"

namespace hgg {
namespace {

using test::TempDir;
using test::write_text;

// A valid MSR real-world file: `frames` frames of 20 "x y z c" rows.
std::string msr_text(int frames) {
  std::string s;
  const Frames f = test::msr_pose_sequence(frames, 1);
  for (int t = 0; t < frames; ++t)
    for (int j = 0; j < 20; ++j)
      s += fmt::format("{:.6f} {:.6f} {:.6f} 1.000000\n", f(t, 3 * j), f(t, 3 * j + 1),
                       f(t, 3 * j + 2));
  return s;
}

// Runs `load` and checks the error names `file`, `line` (0: any) and contains `needle`.
template <class F>
void expect_error(F load, const std::filesystem::path& file, int line, const std::string& needle) {
  try {
    load();
    ADD_FAILURE() << "no error; expected one about " << needle;
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file.string()), std::string::npos) << what;
    if (line > 0) {
      EXPECT_EQ(e.line(), line) << what;
      EXPECT_NE(what.find(fmt::format(":{}:", line)), std::string::npos) << what;
    }
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

std::string replace_line(std::string text, int line, const std::string& with) {
  std::size_t pos = 0;
  for (int i = 1; i < line; ++i) pos = text.find('\n', pos) + 1;
  const std::size_t end = text.find('\n', pos);
  return text.replace(pos, end - pos, with);
}

TEST(BadInput, MsrWrongColumnCount) {
  TempDir dir;
  const auto file = dir / "a01_s01_e01_skeleton3D.txt";
  write_text(file, replace_line(msr_text(3), 27, "0.1 0.2 0.3"));
  expect_error([&] { read_msr(dir.path()); }, file, 27, "3 columns, expected 4");
}

TEST(BadInput, MsrNonNumericToken) {
  TempDir dir;
  const auto file = dir / "a02_s03_e01_skeleton3D.txt";
  write_text(file, replace_line(msr_text(3), 5, "0.1 0.2x 0.3 1"));
  expect_error([&] { read_msr(dir.path()); }, file, 5, "'0.2x' is not a number");
}

TEST(BadInput, MsrTruncatedFrame) {
  TempDir dir;
  const auto file = dir / "a01_s01_e01_skeleton3D.txt";
  std::string text = msr_text(3);
  text = text.substr(0, text.size() - 5 * 29);  // drop the last few joint rows (~29 chars each)
  text = text.substr(0, text.rfind('\n') + 1);
  write_text(file, text);
  expect_error([&] { read_msr(dir.path()); }, file, 41, "truncated frame");
}

TEST(BadInput, MsrEmptyFile) {
  TempDir dir;
  const auto file = dir / "a01_s01_e01_skeleton3D.txt";
  write_text(file, "");
  expect_error([&] { read_msr(dir.path()); }, file, 0, "empty file");
}

TEST(BadInput, MsrDirectoryWithoutFiles) {
  TempDir dir;
  expect_error([&] { read_msr(dir.path()); }, dir.path(), 0, "no MSRAction3D files");
}

TEST(BadInput, MsrDefectsAreCleanedAndReported) {
  TempDir dir;
  std::string text = msr_text(4);
  // Frame 1 all zeros, frame 2 holds a NaN.
  for (int j = 0; j < 20; ++j) text = replace_line(text, 21 + j, "0 0 0 0");
  text = replace_line(text, 45, "nan 0.2 0.3 1");
  write_text(dir / "a01_s01_e01_skeleton3D.txt", text);
  write_text(
      dir / "a01_s01_e02_skeleton3D.txt", std::string(20, '\n') + [] {
        std::string z;
        for (int j = 0; j < 20; ++j) z += "0 0 0 0\n";
        return z;
      }());
  const Dataset d = read_msr(dir.path());
  ASSERT_EQ(d.sequences.size(), 1u);
  EXPECT_EQ(d.sequences[0].frames.rows(), 2);
  EXPECT_EQ(d.sequences[0].source_frames, (std::vector<int>{0, 3}));
  ASSERT_EQ(d.drops.size(), 4u);  // zero frame, NaN frame, zero frame + skip of e02
  EXPECT_EQ(d.drops[0].reason, "all-zero frame");
  EXPECT_EQ(d.drops[1].reason, "non-finite value");
  EXPECT_EQ(d.drops[3].kind, DropRecord::Kind::sequence_skipped);
  EXPECT_EQ(d.drops[3].sequence_id, "a01_s01_e02");
}

TEST(BadInput, UtkinectJointsWrongColumns) {
  TempDir dir;
  write_text(dir / "actionLabel.txt", "s01_e01\nwalk: 1 3\n");
  std::string row = "1";
  for (int i = 0; i < 60; ++i) row += " 0.5";
  write_text(dir / "joints" / "joints_s01_e01.txt", row + "\n" + "2 0.5 0.5\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "joints" / "joints_s01_e01.txt", 2,
               "3 columns, expected 61");
  // Found by fuzz_utkinect_joints: a frame number of 1e309 (inf) was cast to long (undefined
  // behaviour); one past int's range would have wrapped. Both are refused with the line.
  std::string coordinates;
  for (int i = 0; i < 60; ++i) coordinates += " 0.5";
  for (const char* bad : {"1e309", "-inf", "nan", "4294967297", "2.5"}) {
    write_text(dir / "joints" / "joints_s01_e01.txt",
               "1" + coordinates + "\n" + bad + coordinates + "\n");
    expect_error([&] { read_utkinect(dir.path()); }, dir / "joints" / "joints_s01_e01.txt", 2,
                 "is not an integer in -2147483648..2147483647");
  }
}

TEST(BadInput, UtkinectMalformedLabelLine) {
  TempDir dir;
  write_text(dir / "actionLabel.txt", "s01_e01\nwalk: 1 3\nsitDown 5 9\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 3,
               "neither a recording name");
  write_text(dir / "actionLabel.txt", "s01_e01\nwalk: 1 x3\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 2,
               "'x3' is not an integer");
  write_text(dir / "actionLabel.txt", "s01_e01\nfly: 1 3\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 2,
               "unknown action 'fly'");
  // A recording number past int's range names itself (it once ended in "error: stoi").
  write_text(dir / "actionLabel.txt",
             "s01_e01\nwalk: 1 3\ns02_e01\nwalk: 1 3\ns01_e01\nwalk: 1 3\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 5,
               "recording s01_e01 appears again (first at line 1)");
  write_text(dir / "actionLabel.txt", "s01_e01\nwalk: 1 3\ns99999999999_e01\nwalk: 1 3\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 3,
               "subject 99999999999 is outside 0..2147483647");
  // Found by fuzz_utkinect_labels' kind of input: std::regex matched the header by recursing
  // once per digit and overflowed the stack (SIGSEGV) on a header of 200,000 digits.
  write_text(dir / "actionLabel.txt",
             "s01_e01\nwalk: 1 3\ns" + std::string(200000, '7') + "_e01\nwalk: 1 3\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 3,
               "is outside 0..2147483647");
}

TEST(BadInput, UtkinectMissingJointsFile) {
  TempDir dir;
  write_text(dir / "actionLabel.txt", "s01_e01\nwalk: 1 3\ns02_e01\nwalk: 1 3\n");
  std::string row = "1";
  for (int i = 0; i < 60; ++i) row += " 0.5";
  write_text(dir / "joints" / "joints_s01_e01.txt", row + "\n");
  expect_error([&] { read_utkinect(dir.path()); }, dir / "actionLabel.txt", 3,
               "has no joints file");
}

TEST(BadInput, FlorenceWrongColumnsAndInconsistentVideo) {
  TempDir dir;
  auto line = [](int video, int actor, int category) {
    std::string s = fmt::format("{} {} {}", video, actor, category);
    for (int i = 0; i < 45; ++i) s += " 100.5";
    return s + "\n";
  };
  const auto file = dir / "Florence_dataset_WorldCoordinates.txt";
  write_text(file, line(1, 1, 1) + line(1, 1, 1) + "1 1 1 2.0\n");
  expect_error([&] { read_florence(dir.path()); }, file, 3, "4 columns, expected 48");
  write_text(file, line(1, 1, 1) + line(1, 2, 1));
  expect_error([&] { read_florence(dir.path()); }, file, 2, "changes actor/category");
  write_text(file, line(1, 1, 1) + line(2, 1, 1) + line(1, 1, 1));
  expect_error([&] { read_florence(dir.path()); }, file, 3, "appears again");
  write_text(file, line(1, 1, 12));
  expect_error([&] { read_florence(dir.path()); }, file, 1, "idcategory 12");
  // Ids past int's range are refused, not wrapped (3e9 once became -2147483648).
  auto raw = [](const std::string& ids) {
    std::string s = ids;
    for (int i = 0; i < 45; ++i) s += " 100.5";
    return s + "\n";
  };
  write_text(file, line(1, 1, 1) + raw("3000000000 1 1"));
  expect_error([&] { read_florence(dir.path()); }, file, 2, "idvideo 3000000000 is not an integer");
  write_text(file, raw("1 1e300 1"));
  expect_error([&] { read_florence(dir.path()); }, file, 1, "idactor 1e+300 is not an integer");
  write_text(file, raw("1 2147483648 1"));
  expect_error([&] { read_florence(dir.path()); }, file, 1, "idactor");
  write_text(file, raw("1 1 1.5"));
  expect_error([&] { read_florence(dir.path()); }, file, 1, "idcategory 1.5 is not an integer");
}

// A generic dataset with a 6-joint topology.
void write_tiny_generic(const std::filesystem::path& dir) {
  write_text(dir / "topology.json", R"({"joints": ["root", "lhip", "rhip", "head", "larm", "rarm"],
  "bones": [["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["head","rarm"]],
  "parts": {"torso": ["root", "head"], "left_arm": ["larm"], "right_arm": ["rarm"],
            "left_leg": ["lhip"], "right_leg": ["rhip"]},
  "ego": {"stomach": "root", "left_hip": "lhip", "right_hip": "rhip"}, "units": "m"})");
  std::string frames;
  for (int t = 0; t < 3; ++t)
    frames += fmt::format("0 0 {0} -0.1 -0.1 {0} 0.1 -0.1 {0} 0 0.5 {0} -0.3 0.4 {0} 0.3 0.4 {0}\n",
                          2 + 0.01 * t);
  write_text(dir / "seq" / "one.txt", frames);
  write_text(dir / "manifest.csv", "id,file,label,subject\nfirst,seq/one.txt,wave,1\n");
}

TEST(BadInput, GenericJointCountDoesNotMatchTopology) {
  TempDir dir;
  write_tiny_generic(dir.path());
  EXPECT_EQ(read_generic(dir.path()).sequences.size(), 1u);
  write_text(dir / "seq" / "one.txt",
             "0 0 2 -0.1 -0.1 2 0.1 -0.1 2 0 0.5 2 -0.3 0.4 2 0.3 0.4 2\n0 0 2 0 0 2\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "seq" / "one.txt", 2,
               "6 columns, expected 18");
}

TEST(BadInput, GenericManifestRowWithMissingFile) {
  TempDir dir;
  write_tiny_generic(dir.path());
  write_text(dir / "manifest.csv",
             "id,file,label,subject\nfirst,seq/one.txt,wave,1\nsecond,seq/two.txt,wave,2\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 3,
               "seq/two.txt' does not exist");
}

TEST(BadInput, GenericManifestProblems) {
  TempDir dir;
  write_tiny_generic(dir.path());
  write_text(dir / "manifest.csv", "id,file,label\nfirst,seq/one.txt,wave\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 1, "no 'subject' column");
  write_text(dir / "manifest.csv", "id,file,label,subject\nfirst,seq/one.txt,wave,one\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2,
               "'one' is not an integer");
  // A manifest with no rows loads nothing: an error, not an empty success.
  write_text(dir / "manifest.csv", "id,file,label,subject\n");
  expect_error(
      [&] {
        load_dataset({"generic", dir.path(), "all", ""});
      },
      dir.path(), 0, "no sequences");
  // Files outside the dataset's directory, and files that are not regular, are refused.
  write_text(dir / "outside.txt", "0 0 0\n");
  std::filesystem::create_directories(dir / "inner");
  std::filesystem::copy(dir / "topology.json", dir / "inner" / "topology.json");
  write_text(dir / "inner" / "manifest.csv", "id,file,label,subject\nx,../outside.txt,wave,1\n");
  expect_error([&] { read_generic(dir / "inner"); }, dir / "inner" / "manifest.csv", 2,
               "outside the dataset directory");
  write_text(dir / "inner" / "manifest.csv", "id,file,label,subject\nx,/dev/zero,wave,1\n");
  expect_error([&] { read_generic(dir / "inner"); }, dir / "inner" / "manifest.csv", 2,
               "outside the dataset directory");
  expect_error([&] { read_topology("/dev/zero"); }, "/dev/zero", 0, "not a regular file");
  ASSERT_EQ(::mkfifo((dir / "fifo.json").c_str(), 0600), 0);
  expect_error([&] { read_topology(dir / "fifo.json"); }, dir / "fifo.json", 0,
               "not a regular file");
  // Found by fuzz_generic_manifest: a column named twice made a row read past its fields.
  write_text(dir / "manifest.csv",
             "id,file,label,subject,start,subject,end\nfirst,seq/one.txt,wave,1,0,1\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 1,
               "column 'subject' appears twice in the header");
  // Ids and labels go into JSON outputs, which hold UTF-8 only: the JSON library's writer
  // throws on anything else (found by fuzz_set, for a --set value).
  write_text(dir / "manifest.csv", "id,file,label,subject\nfirst,seq/one.txt,wave\x84,1\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2, "not UTF-8 text");
  write_text(dir / "classes.txt", "wave\nclap\xc0\xaf\n");  // an overlong '/'
  expect_error([&] { read_generic(dir.path()); }, dir / "classes.txt", 2, "not UTF-8 text");
  std::filesystem::remove(dir / "classes.txt");
  write_text(dir / "manifest.csv",
             "id,file,label,subject\nfirst,seq/one.txt,caf\xc3\xa9 \xe2\x9c\x8b,1\n");
  EXPECT_EQ(read_generic(dir.path()).class_names.at(0),
            "caf\xc3\xa9 \xe2\x9c\x8b");  // UTF-8 is fine
  // An empty label was once a class named "".
  write_text(dir / "manifest.csv", "id,file,label,subject\nfirst,seq/one.txt, ,1\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2, "empty label");
  // Not wrapped: subject 9999999999 was once 1410065407, start 4294967296 once 0.
  write_text(dir / "manifest.csv", "id,file,label,subject\nfirst,seq/one.txt,wave,9999999999\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2,
               "subject 9999999999 is outside");
  write_text(dir / "manifest.csv",
             "id,file,label,subject,start,end\nfirst,seq/one.txt,wave,1,4294967296,4294967297\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2,
               "start 4294967296 is outside");
  write_text(dir / "manifest.csv",
             "id,file,label,subject\nfirst,seq/one.txt,wave,1\nfirst,seq/one.txt,wave,1\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 3, "appears twice");
  write_text(dir / "manifest.csv",
             "id,file,label,subject,start,end\nfirst,seq/one.txt,wave,1,1,7\n");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 2,
               "not within the 3 frames");
  write_text(dir / "manifest.csv", "");
  expect_error([&] { read_generic(dir.path()); }, dir / "manifest.csv", 0, "empty");
}

TEST(BadInput, GenericTopologyNotATree) {
  TempDir dir;
  write_tiny_generic(dir.path());
  std::string topo = test::read_text(dir / "topology.json");
  topo.replace(topo.find(R"(["head","rarm"])"), 15, R"(["larm","root"])");
  write_text(dir / "topology.json", topo);
  expect_error([&] { read_generic(dir.path()); }, dir / "topology.json", 0, "not a tree");
}

// A number past double's range is the JSON library's out-of-range error, not a parse error: it
// once reached the user without the file's name.
TEST(BadInput, JsonNumberOutOfRangeNamesTheFile) {
  TempDir dir;
  const auto file = dir / "topology.json";
  write_text(file, R"({"joints": ["a", "b"], "bones": [["a", "b"]], "scale": 1e309})");
  expect_error([&] { read_topology(file); }, file, 0, "invalid JSON");
}

// A split file's seed is a non-negative integer: -1 was once read as 2^64 - 1.
TEST(BadInput, SplitSeedOutOfRange) {
  TempDir dir;
  const auto file = dir / "split.json";
  auto split_with_seed = [](const std::string& seed) {
    return R"({"format": "hgg-split", "version": 1, "dataset": "florence", "subset": "all",
      "protocol": "loso", "seed": )" +
           seed + R"(, "folds": [{"train": ["a"], "test": ["b"]}]})";
  };
  write_text(file, split_with_seed("3"));
  EXPECT_EQ(read_split(file).seed, 3u);
  write_text(file, split_with_seed("-1"));
  expect_error([&] { read_split(file); }, file, 0, "seed -1: expected an integer in 0..");
  write_text(file, split_with_seed("1e300"));
  expect_error([&] { read_split(file); }, file, 0, "seed 1e+300");
}

// A split whose train and test share an id would score sequences it trained on (it was once
// accepted, and scored 77.8 %); duplicate ids and unknown keys are refused as well.
TEST(BadInput, SplitOverlapsDuplicatesAndUnknownKeys) {
  TempDir dir;
  const auto file = dir / "split.json";
  auto split_with = [](const std::string& fold, const std::string& extra = "") {
    return R"({"format": "hgg-split", "version": 1, "dataset": "florence", "subset": "all",
      "protocol": "loso", "seed": 0, "folds": [)" +
           fold + "]" + extra + "}";
  };
  write_text(file, split_with(R"({"train": ["a", "b"], "test": ["c"]})"));
  EXPECT_EQ(read_split(file).folds.size(), 1u);
  write_text(file, split_with(R"({"train": ["a", "b"], "test": ["c"]},
                                 {"train": ["a", "c"], "test": ["b", "a"]})"));
  expect_error([&] { read_split(file); }, file, 0, "fold 1: id 'a' is in both train and test");
  write_text(file, split_with(R"({"train": ["a", "a"], "test": ["c"]})"));
  expect_error([&] { read_split(file); }, file, 0, "fold 0: id 'a' appears twice in train");
  write_text(file, split_with(R"({"train": ["a"], "test": ["c"], "validation": ["c"]})"));
  expect_error([&] { read_split(file); }, file, 0, "in both test and validation");
  write_text(file, split_with(R"({"train": ["a"], "test": ["c"]})", R"(, "comment": "x")"));
  expect_error([&] { read_split(file); }, file, 0, "unknown key 'comment'");
  write_text(file, split_with(R"({"train": ["a"], "tests": ["c"]})"));
  expect_error([&] { read_split(file); }, file, 0, "unknown key 'tests' in a fold");
}

// Never replacing without --force is one step: of two writers of one new file, the second gets
// "exists" and the first's content stays (two hgg train -o same.hgg once both succeeded, the
// second replacing the first). Neither leaves a temporary file behind.
TEST(BadInput, WritingANewFileNeverReplacesOne) {
  TempDir dir;
  const auto file = dir / "m.hgg";
  write_file_atomically(file, "first", Replace::no);
  expect_error([&] { write_file_atomically(file, "second", Replace::no); }, file, 0, "exists");
  EXPECT_EQ(test::read_text(file), "first");
  write_file_atomically(file, "third");  // Replace::yes, as --force
  EXPECT_EQ(test::read_text(file), "third");
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    ++entries;
    EXPECT_EQ(e.path().filename(), "m.hgg");
  }
  EXPECT_EQ(entries, 1);
}

// A writer killed while it filled a named temporary file or directory left it for ever; the next
// write to the same target now removes what a process that no longer runs left, and nothing else.
TEST(BadInput, TheNextWriteRemovesWhatAKilledWriterLeft) {
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);  // `child` is now a process id nobody runs
  TempDir dir;
  const auto stale_file = dir / fmt::format(".out.json.tmp-{}-deadbeef", child);
  const auto live_file = dir / fmt::format(".out.json.tmp-{}-12345678", ::getpid());
  const auto not_ours = dir / ".out.json.tmp-notes";
  const auto stale_dir = dir / fmt::format(".converted.tmp-{}-0badf00d", child);
  for (const auto& f : {stale_file, live_file, not_ours}) write_text(f, "partial");
  write_text(stale_dir / "sequences" / "a.txt", "0 0 0\n");
  write_file_atomically(dir / "out.json", "{}");
  EXPECT_FALSE(std::filesystem::exists(stale_file));
  EXPECT_TRUE(std::filesystem::exists(live_file));  // a running writer's
  EXPECT_TRUE(std::filesystem::exists(not_ours));
  EXPECT_TRUE(std::filesystem::exists(stale_dir));  // another target's
  EXPECT_EQ(test::read_text(dir / "out.json"), "{}");
  TempDir source;
  write_tiny_generic(source.path());
  write_generic(read_generic(source.path()), dir / "converted");
  EXPECT_FALSE(std::filesystem::exists(stale_dir));
  EXPECT_EQ(read_generic(dir / "converted").sequences.size(), 1u);
}

}  // namespace
}  // namespace hgg
