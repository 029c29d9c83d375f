#include "ompl-bridge/include/ompl_bridge.h"

#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/prm/ConnectionStrategy.h>
#include <ompl/geometric/planners/prm/LazyPRM.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/util/Console.h>

#include <chrono>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "ompl-bridge/src/lib.rs.h"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace ompl_bridge {

namespace {

// Status codes shared with lib.rs (PlanStatus).
constexpr std::int32_t kSolved = 0;
constexpr std::int32_t kInvalidStart = 1;
constexpr std::int32_t kInvalidGoal = 2;
constexpr std::int32_t kTimeout = 3;

// Independent streams derived from the user's seed, one per RNG consumer.
constexpr std::uint64_t kStreamPlanner = 1;
constexpr std::uint64_t kStreamSimplifier = 2;
constexpr std::uint64_t kStreamSamplers = 1000;

// Length of a random-bounce walk when expanding the roadmap (PRM.cpp's
// private MAX_RANDOM_BOUNCE_STEPS).
constexpr std::size_t kBounceSteps = 5;

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::uint_fast32_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  // mt19937 keeps 32 bits of its seed; 0 is avoided because OMPL treats a
  // zero seed as "pick one".
  const auto s = static_cast<std::uint32_t>(splitmix64(seed ^ splitmix64(stream)));
  return s == 0 ? 1u : s;
}


// OMPL seeds every RNG from one process-global generator, so results would
// depend on what else the process created first; local seeds avoid that.
class SeededSampler : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace *space, std::uint_fast32_t seed)
      : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

class SeededSimplifier : public og::PathSimplifier {
 public:
  SeededSimplifier(const ob::SpaceInformationPtr &si, std::uint_fast32_t seed)
      : og::PathSimplifier(si) {
    rng_.setLocalSeed(seed);
  }
};

class RustChecker : public ob::StateValidityChecker {
 public:
  RustChecker(const ob::SpaceInformationPtr &si, rust::Box<ValidityFn> f,
              unsigned dim)
      : ob::StateValidityChecker(si), f_(std::move(f)), dim_(dim) {}

  bool isValid(const ob::State *state) const override {
    const auto *s = state->as<ob::RealVectorStateSpace::StateType>();
    return validity_call(*f_, rust::Slice<const double>(s->values, dim_));
  }

  void replace(rust::Box<ValidityFn> f) { f_ = std::move(f); }
  bool panicked() const { return validity_panicked(*f_); }

 private:
  rust::Box<ValidityFn> f_;
  unsigned dim_;
};

// PRM whose roadmap grows by milestone counts instead of by time and in the
// calling thread (PRM::solve grows it for time slices while a second thread
// looks for a solution, so its result depends on timing).
class DeterministicPrm : public og::PRM {
 public:
  DeterministicPrm(const ob::SpaceInformationPtr &si, std::uint_fast32_t seed)
      : og::PRM(si) {
    rng_.setLocalSeed(seed);
  }

  std::size_t grow(std::size_t milestones,
                   const ob::PlannerTerminationCondition &outer) {
    ensure_samplers();
    std::size_t added = 0;
    bool expand = false;
    while (added < milestones && !outer()) {
      added += step(expand, std::min<std::size_t>(batch_, milestones - added),
                    outer);
      expand = !expand;
    }
    return added;
  }

  ob::PlannerStatus solve_deterministic(
      const ob::PlannerTerminationCondition &ptc) {
    checkValidity();
    ensure_samplers();
    const ob::State *st = pis_.nextStart();
    if (st == nullptr) return ob::PlannerStatus::INVALID_START;
    const Vertex start = addMilestone(si_->cloneState(st));
    startM_.push_back(start);
    const ob::State *gs = pis_.nextGoal(ptc);
    if (gs == nullptr) return ob::PlannerStatus::INVALID_GOAL;
    const Vertex goal = addMilestone(si_->cloneState(gs));
    goalM_.push_back(goal);

    bool expand = false;
    while (!sameComponent(start, goal)) {
      if (ptc()) return ob::PlannerStatus::TIMEOUT;
      step(expand, expand ? batch_ / 2 + 1 : batch_, ptc);
      expand = !expand;
    }
    pdef_->addSolutionPath(constructSolution(start, goal), false, 0.0,
                           getName());
    return ob::PlannerStatus::EXACT_SOLUTION;
  }

  void set_batch(std::size_t batch) { batch_ = std::max<std::size_t>(1, batch); }

 private:
  void ensure_samplers() {
    if (!isSetup()) setup();
    if (!sampler_) sampler_ = si_->allocValidStateSampler();
    if (!simpleSampler_) simpleSampler_ = si_->allocStateSampler();
  }

  // Adds up to n milestones by sampling (or by random bounce from poorly
  // connected milestones, as PRM's own expansion does). Stops on the count,
  // on a cap on termination checks (a space with no free state would
  // otherwise spin) or on the outer deadline.
  std::size_t step(bool expand, std::size_t n,
                   const ob::PlannerTerminationCondition &outer) {
    const std::size_t before = milestoneCount();
    const std::size_t target = before + n;
    std::size_t checks = 0;
    const std::size_t cap = 20 * n + 100;
    const ob::PlannerTerminationCondition ptc([&] {
      return milestoneCount() >= target || ++checks > cap || outer();
    });
    std::vector<ob::State *> work(kBounceSteps);
    si_->allocStates(work);
    if (expand && milestoneCount() > 0) {
      expandRoadmap(ptc, work);
    } else {
      growRoadmap(ptc, work[0]);
    }
    si_->freeStates(work);
    return milestoneCount() - before;
  }

  std::size_t batch_ = 50;
};

// LazyPRM is single-threaded and stops at the first collision-free path
// (its default objective has an infinite cost threshold), so it is
// deterministic given seeded samplers. grow() adds unchecked milestones.
class SeededLazyPrm : public og::LazyPRM {
 public:
  SeededLazyPrm(const ob::SpaceInformationPtr &si, unsigned max_neighbors)
      : og::LazyPRM(si), max_neighbors_(max_neighbors) {}

  // LazyPRM::setMaxNearestNeighbors before setup() builds its bounded
  // strategy with the range still 0 (no edges ever); so connect here, after
  // setup() has configured the range.
  void setup() override {
    og::LazyPRM::setup();
    if (isSetup()) {
      connectionStrategy_ =
          og::KBoundedStrategy<Vertex>(max_neighbors_, maxDistance_, nn_);
    }
  }

  std::size_t grow(std::size_t milestones,
                   const ob::PlannerTerminationCondition &outer) {
    if (!isSetup()) setup();
    ob::State *work = si_->allocState();
    std::size_t added = 0;
    while (added < milestones && !outer()) {
      sampler_->sampleUniform(work);
      addMilestone(si_->cloneState(work));
      ++added;
    }
    si_->freeState(work);
    return added;
  }

 private:
  unsigned max_neighbors_;
};

class TracingOutput : public ompl::msg::OutputHandler {
 public:
  void log(const std::string &text, ompl::msg::LogLevel level,
           const char * /*filename*/, int /*line*/) override {
    std::int32_t l = 0;
    switch (level) {
      case ompl::msg::LOG_ERROR: l = 3; break;
      case ompl::msg::LOG_WARN: l = 2; break;
      case ompl::msg::LOG_INFO: l = 1; break;
      default: l = 0; break;
    }
    // Bytes, not rust::Str: OMPL text is not guaranteed to be UTF-8.
    ompl_log(l, rust::Slice<const std::uint8_t>(
                    reinterpret_cast<const std::uint8_t *>(text.data()),
                    text.size()));
  }
};

// The time limit, or a panic in the Rust closure (the result is an error
// then, so there is no point in planning on).
ob::PlannerTerminationCondition deadline(double seconds,
                                         std::shared_ptr<RustChecker> checker) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                       std::chrono::duration<double>(seconds));
  return ob::PlannerTerminationCondition([end, checker] {
    return std::chrono::steady_clock::now() >= end || checker->panicked();
  });
}

}  // namespace

struct Planner::Impl {
  unsigned dim = 0;
  std::uint64_t seed = 0;
  bool lazy = false;
  bool simplify = true;
  std::uint32_t max_neighbors = 10;
  std::uint32_t batch = 50;
  std::shared_ptr<ob::RealVectorStateSpace> space;
  ob::SpaceInformationPtr si;
  std::shared_ptr<RustChecker> checker;
  std::shared_ptr<std::uint64_t> sampler_count;
  ob::OptimizationObjectivePtr objective;
  std::shared_ptr<DeterministicPrm> prm;
  std::shared_ptr<SeededLazyPrm> lazy_prm;
  ob::PlannerPtr planner;

  // A fresh planner and a restarted sampler seed sequence: after clear() the
  // same queries give the same paths as on a new Planner.
  void rebuild() {
    *sampler_count = 0;
    if (lazy) {
      lazy_prm = std::make_shared<SeededLazyPrm>(si, max_neighbors);
      prm.reset();
      planner = lazy_prm;
    } else {
      prm = std::make_shared<DeterministicPrm>(si, derive_seed(seed, kStreamPlanner));
      prm->setMaxNearestNeighbors(max_neighbors);
      prm->set_batch(batch);
      lazy_prm.reset();
      planner = prm;
    }
  }

  ob::ProblemDefinitionPtr new_problem() const {
    auto pdef = std::make_shared<ob::ProblemDefinition>(si);
    pdef->setOptimizationObjective(objective);
    return pdef;
  }

  // PRM::setup needs a problem definition (for the objective), so setup is
  // deferred until one is attached.
  void attach(const ob::ProblemDefinitionPtr &pdef) {
    planner->setProblemDefinition(pdef);
    if (!planner->isSetup()) planner->setup();
  }
};

Planner::Planner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Planner::~Planner() = default;

std::unique_ptr<Planner> new_planner(rust::Slice<const double> lower,
                                     rust::Slice<const double> upper,
                                     rust::Box<ValidityFn> validity,
                                     const PlannerConfig &config) {
  if (lower.size() == 0 || lower.size() != upper.size()) {
    throw std::invalid_argument("bounds need the same, non-zero, length");
  }
  auto impl = std::make_unique<Planner::Impl>();
  impl->dim = static_cast<unsigned>(lower.size());
  impl->seed = config.seed;
  impl->lazy = config.lazy;
  impl->simplify = config.simplify;
  impl->max_neighbors = config.max_neighbors;
  impl->batch = config.batch;

  impl->space = std::make_shared<ob::RealVectorStateSpace>(impl->dim);
  ob::RealVectorBounds bounds(impl->dim);
  for (unsigned i = 0; i < impl->dim; ++i) {
    bounds.setLow(i, lower[i]);
    bounds.setHigh(i, upper[i]);
  }
  impl->space->setBounds(bounds);
  impl->space->setLongestValidSegmentFraction(config.resolution);
  impl->sampler_count = std::make_shared<std::uint64_t>(0);
  {
    const auto count = impl->sampler_count;
    const std::uint64_t seed = config.seed;
    impl->space->setStateSamplerAllocator(
        [count, seed](const ob::StateSpace *s) -> ob::StateSamplerPtr {
          return std::make_shared<SeededSampler>(
              s, derive_seed(seed, kStreamSamplers + (*count)++));
        });
  }

  impl->si = std::make_shared<ob::SpaceInformation>(impl->space);
  impl->checker =
      std::make_shared<RustChecker>(impl->si, std::move(validity), impl->dim);
  impl->si->setStateValidityChecker(impl->checker);
  impl->si->setup();

  auto objective = std::make_shared<ob::PathLengthOptimizationObjective>(impl->si);
  // Any path satisfies it: planners stop at the first one instead of
  // optimising until the deadline (which would make results timing-dependent).
  objective->setCostThreshold(objective->infiniteCost());
  impl->objective = objective;
  impl->rebuild();
  return std::make_unique<Planner>(std::move(impl));
}

std::int32_t Planner::solve(rust::Slice<const double> start,
                            rust::Slice<const double> goal, double time_limit,
                            rust::Vec<double> &waypoints,
                            rust::Vec<double> &dense) {
  Impl &m = *impl_;
  if (start.size() != m.dim || goal.size() != m.dim) {
    throw std::invalid_argument("start/goal dimension mismatch");
  }
  ob::ScopedState<ob::RealVectorStateSpace> s(m.space), g(m.space);
  for (unsigned i = 0; i < m.dim; ++i) {
    s[i] = start[i];
    g[i] = goal[i];
  }
  auto pdef = m.new_problem();
  pdef->setStartAndGoalStates(s, g);
  m.attach(pdef);  // also clears the previous query, keeping the roadmap

  const auto ptc = deadline(time_limit, m.checker);
  const ob::PlannerStatus status =
      m.lazy ? m.lazy_prm->solve(ptc) : m.prm->solve_deterministic(ptc);
  m.planner->clearQuery();
  if (status == ob::PlannerStatus::INVALID_START) return kInvalidStart;
  if (status == ob::PlannerStatus::INVALID_GOAL) return kInvalidGoal;
  if (status != ob::PlannerStatus::EXACT_SOLUTION || !pdef->hasExactSolution()) {
    return kTimeout;
  }

  og::PathGeometric path(
      *std::static_pointer_cast<og::PathGeometric>(pdef->getSolutionPath()));
  if (m.simplify) {
    // Fixed rounds rather than a deadline, for reproducible output.
    SeededSimplifier simplifier(m.si, derive_seed(m.seed, kStreamSimplifier));
    for (int round = 0; round < 4; ++round) {
      bool changed = simplifier.reduceVertices(path);
      changed = simplifier.shortcutPath(path) || changed;
      if (!changed) break;
    }
  }
  const auto push = [&](const og::PathGeometric &p, rust::Vec<double> &out) {
    out.clear();
    out.reserve(p.getStateCount() * m.dim);
    for (std::size_t k = 0; k < p.getStateCount(); ++k) {
      const auto *st = p.getState(k)->as<ob::RealVectorStateSpace::StateType>();
      for (unsigned i = 0; i < m.dim; ++i) out.push_back(st->values[i]);
    }
  };
  push(path, waypoints);
  // interpolate() inserts exactly the states the discrete motion validator
  // checks at this resolution.
  path.interpolate();
  push(path, dense);
  return kSolved;
}

std::size_t Planner::grow(std::uint32_t milestones, double time_limit) {
  Impl &m = *impl_;
  m.attach(m.new_problem());
  const auto ptc = deadline(time_limit, m.checker);
  return m.lazy ? m.lazy_prm->grow(milestones, ptc) : m.prm->grow(milestones, ptc);
}

void Planner::clear() { impl_->rebuild(); }

void Planner::set_validity(rust::Box<ValidityFn> validity) {
  impl_->checker->replace(std::move(validity));
  // Edges (PRM) and cached validity flags (LazyPRM) belong to the old scene.
  impl_->rebuild();
}

std::size_t Planner::milestone_count() const {
  return impl_->lazy ? impl_->lazy_prm->milestoneCount()
                     : impl_->prm->milestoneCount();
}

std::size_t Planner::edge_count() const {
  return impl_->lazy ? impl_->lazy_prm->edgeCount() : impl_->prm->edgeCount();
}

void set_ompl_log_level(std::int32_t level) {
  static std::once_flag once;
  std::call_once(once, [] {
    // Leaked on purpose: OMPL keeps the raw pointer until process exit.
    ompl::msg::useOutputHandler(new TracingOutput());
  });
  ompl::msg::LogLevel l = ompl::msg::LOG_NONE;
  switch (level) {
    case 0: l = ompl::msg::LOG_DEBUG; break;
    case 1: l = ompl::msg::LOG_INFO; break;
    case 2: l = ompl::msg::LOG_WARN; break;
    case 3: l = ompl::msg::LOG_ERROR; break;
    default: l = ompl::msg::LOG_NONE; break;
  }
  ompl::msg::setLogLevel(l);
}

}  // namespace ompl_bridge
