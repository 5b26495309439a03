// hgg convert: any supported dataset into the generic format.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <memory>

#include "cli.h"
#include "hgg/io.h"

namespace hgg::cli {

void add_convert(CLI::App& app, std::ostream& out, std::ostream&) {
  struct Options {
    DatasetOptions data;
    std::string output;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "convert",
      "Write a dataset (after cleaning) in the generic format: topology.json, classes.txt, "
      "manifest.csv and one file per sequence (docs/DATA_FORMAT.md)");
  o->data.add_to(*sub);
  sub->add_option("-o,--output", o->output, "Output directory (must not exist, or be empty)")
      ->required();
  sub->callback([o, &out] {
    const Dataset d = o->data.load();
    write_generic(d, o->output);
    long frames = 0;
    for (const auto& s : d.sequences) frames += s.frames.rows();
    fmt::print(out, "wrote {} sequences ({} frames, {} classes) of {} to {}\n", d.sequences.size(),
               frames, d.class_names.size(), d.name, o->output);
    if (!d.drops.empty())
      fmt::print(out,
                 "{} drop/note records from loading are not part of the output; "
                 "see hgg inspect\n",
                 d.drops.size());
  });
}

}  // namespace hgg::cli
