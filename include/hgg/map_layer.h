// A self-organising layer of the hierarchy: what the pipeline needs of a growing grid, a SOM or
// any map added later, so that it trains and reports every layer the same way.
#pragma once

#include <vector>

#include "hgg/map.h"

namespace hgg {

class MapLayer {
 public:
  virtual ~MapLayer() = default;
  // Requires: validate(set) passes. Trains from scratch (the map's own initialisation and
  // seed); calls on_epoch after every epoch.
  virtual void fit(const TrainingSet& set, const EpochCallback& on_epoch) = 0;
  virtual const NeuronGrid& grid() const = 0;
  virtual const std::vector<EpochStats>& stats() const = 0;  // one entry per epoch of the fit
  virtual int planned_epochs() const = 0;                    // what fit will run
  // Growing maps: every insertion, and the epoch in which growth ended (0 if it did not). A map
  // of fixed size has none.
  virtual const std::vector<InsertionEvent>& insertions() const;
  virtual int growth_epochs() const { return 0; }

 protected:
  MapLayer() = default;
  MapLayer(const MapLayer&) = default;
  MapLayer& operator=(const MapLayer&) = default;
};

}  // namespace hgg
