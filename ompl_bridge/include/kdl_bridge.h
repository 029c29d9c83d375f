// KDL side of the bridge: a serial chain of revolute DH joints with optional
// fixed base and tool frames, forward kinematics, the Jacobian and one LMA IK
// attempt. KDL headers stay in the .cc so the generated bridge code compiles fast.
#pragma once

#include <cstdint>
#include <memory>

#include "rust/cxx.h"

namespace ompl_bridge {

class KdlChain {
 public:
  struct Impl;
  explicit KdlChain(std::unique_ptr<Impl> impl);
  ~KdlChain();

  std::size_t joint_count() const;
  // Pose of the tool in the world frame as a row-major 4x4 (16 values).
  void fk(rust::Slice<const double> q, rust::Slice<double> pose) const;
  // 6 x n, row-major: rows 0-2 linear, 3-5 angular velocity of the tool
  // point, both in the world frame.
  void jacobian(rust::Slice<const double> q, rust::Slice<double> jac) const;
  const Impl &impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// dh: 4 values per joint (a, alpha, d, theta_offset); base and tool: 16
// row-major values each.
std::unique_ptr<KdlChain> new_kdl_chain(rust::Slice<const double> dh,
                                        rust::Slice<const double> base,
                                        rust::Slice<const double> tool);

// ChainIkSolverPos_LMA bound to one chain; the chain must outlive it.
class LmaSolver {
 public:
  struct Impl;
  explicit LmaSolver(std::unique_ptr<Impl> impl);
  ~LmaSolver();

  // One LMA run from `seed` towards the row-major target; returns KDL's code.
  std::int32_t solve(rust::Slice<const double> seed,
                     rust::Slice<const double> target,
                     rust::Slice<double> q_out);
  std::int32_t last_iterations() const;

 private:
  std::unique_ptr<Impl> impl_;
};

std::unique_ptr<LmaSolver> new_lma_solver(const KdlChain &chain,
                                          rust::Slice<const double> weights,
                                          double eps, std::int32_t max_iter);

// Whether KDL's Eigen::JacobiSVD calls bind to KDL's own instantiation (false
// when libompl precedes liborocos-kdl in the symbol lookup order).
bool kdl_svd_binds_to_kdl();

}  // namespace ompl_bridge
