// OMPL side of the bridge: PRM or LazyPRM on a bounded RealVectorStateSpace
// whose validity checker calls back into Rust. OMPL headers stay in the .cc.
#pragma once

#include <cstdint>
#include <memory>

#include "rust/cxx.h"

namespace ompl_bridge {

struct ValidityFn;     // Rust closure (opaque)
struct PlannerConfig;  // shared struct, defined by the bridge

class Planner {
 public:
  struct Impl;
  explicit Planner(std::unique_ptr<Impl> impl);
  ~Planner();

  // Returns a PlanStatus code (see lib.rs). On success fills row-major state
  // lists: the (simplified) waypoints and the path interpolated at the
  // motion-check resolution.
  std::int32_t solve(rust::Slice<const double> start,
                     rust::Slice<const double> goal, double time_limit,
                     rust::Vec<double> &waypoints, rust::Vec<double> &dense);
  // Adds milestones (count-bounded, so deterministic); returns how many.
  std::size_t grow(std::uint32_t milestones, double time_limit);
  // Drops the roadmap and all planner state; the next query starts afresh.
  void clear();
  void set_validity(rust::Box<ValidityFn> validity);
  std::size_t milestone_count() const;
  std::size_t edge_count() const;

 private:
  std::unique_ptr<Impl> impl_;
};

std::unique_ptr<Planner> new_planner(rust::Slice<const double> lower,
                                     rust::Slice<const double> upper,
                                     rust::Box<ValidityFn> validity,
                                     const PlannerConfig &config);

// level: 0 debug, 1 info, 2 warn, 3 error, 4 none. Installs (once) the
// handler that forwards OMPL's console to Rust's tracing.
void set_ompl_log_level(std::int32_t level);

}  // namespace ompl_bridge
