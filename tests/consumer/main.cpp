// Uses an installed hgg: a built-in topology, a growing grid fitted on a few rows, and the
// parameters as JSON, so that the core, the IO layer and their dependencies all link.
#include <cstdio>
#include <vector>

#include "hgg/config.h"
#include "hgg/growing_grid.h"
#include "hgg/io.h"

int main() {
  const hgg::Topology t = hgg::msr_topology();
  std::vector<float> rows;
  for (int i = 0; i < 200; ++i) rows.insert(rows.end(), {0.01f * i, 1.0f - 0.005f * i});
  hgg::GrowingGridParams p;
  p.max_neurons = 16;
  p.epochs = 5;
  hgg::GrowingGrid grid(p);
  grid.fit(hgg::rows_as_blocks(rows.data(), 200, 2));
  const auto params = hgg::to_json(hgg::PipelineParams{});
  std::printf("%d joints, %d neurons, %zu parameter sections\n", t.joint_count(),
              grid.grid().size(), params.size());
  return t.joint_count() == 20 && grid.grid().size() > 4 ? 0 : 1;
}
