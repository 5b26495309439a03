// hgg split: write a split (sequence ids per fold) so that any run can be repeated exactly.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <memory>

#include "cli.h"
#include "hgg/io.h"

namespace hgg::cli {

void add_split(CLI::App& app, std::ostream& out, std::ostream&) {
  struct Options {
    DatasetOptions data;
    std::string protocol;
    std::uint64_t seed = 0;
    std::string output;
    bool force = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "split",
      "Write the train/test sequence ids of a protocol to a file that train and eval accept. "
      "rand25: class-stratified random 25% test (subjects on both sides, as in the paper); cs: "
      "subjects 1,3,5,7,9 train, 2,4,6,8,10 test; loso: one fold per subject.");
  o->data.add_to(*sub);
  sub->add_option("--protocol", o->protocol,
                  "rand25 | rand25-cv10 | cs | cs-all | loso (docs/PROTOCOLS.md)")
      ->required()
      ->check(CLI::IsMember(protocol_names()));
  sub->add_option("--seed", o->seed, "Seed (rand25)")->capture_default_str();
  sub->add_option("-o,--output", o->output, "Split file (JSON)")->required();
  sub->add_flag("--force", o->force, "Replace an existing file");
  sub->callback([o, &out] {
    check_output_free(o->output, o->force);
    const Dataset d = o->data.load();
    const Split s = make_split(d, o->data.subset, o->protocol, o->seed);
    write_split(s, o->output);
    fmt::print(out, "wrote {} fold(s) of {} on {} ({} sequences) to {}\n", s.folds.size(),
               o->protocol, d.name, d.sequences.size(), o->output);
    for (std::size_t i = 0; i < s.folds.size() && i < 12; ++i)
      fmt::print(out, "  fold {}: {} train, {} test\n", i, s.folds[i].train.size(),
                 s.folds[i].test.size());
  });
}

}  // namespace hgg::cli
