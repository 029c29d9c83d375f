#include "ompl-bridge/include/kdl_bridge.h"

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>

#include <dlfcn.h>

#include <stdexcept>
#include <string>

#include "ompl-bridge/src/lib.rs.h"

namespace ompl_bridge {

namespace {

KDL::Frame frame_from_row_major(rust::Slice<const double> m) {
  if (m.size() != 16) {
    throw std::invalid_argument("a transform needs 16 row-major values, got " +
                                std::to_string(m.size()));
  }
  // KDL::Rotation's 9-argument constructor takes the elements row by row.
  return KDL::Frame(
      KDL::Rotation(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]),
      KDL::Vector(m[3], m[7], m[11]));
}

void frame_to_row_major(const KDL::Frame &f, rust::Slice<double> out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[4 * i + j] = f.M(i, j);
    out[4 * i + 3] = f.p(i);
  }
  out[12] = 0.0;
  out[13] = 0.0;
  out[14] = 0.0;
  out[15] = 1.0;
}

void fill_joints(rust::Slice<const double> q, KDL::JntArray &out) {
  if (q.size() != out.rows()) {
    throw std::invalid_argument("expected " + std::to_string(out.rows()) +
                                " joint values, got " +
                                std::to_string(q.size()));
  }
  for (std::size_t i = 0; i < q.size(); ++i) out(i) = q[i];
}

// Eigen::JacobiSVD<MatrixXd, 2>::allocate, which KDL's LMA uses and libompl
// also exports (from an older Eigen, it seems: its layout differs).
constexpr const char *kSvdAllocate =
    "_ZN5Eigen9JacobiSVDINS_6MatrixIdLin1ELin1ELi0ELin1ELin1EEELi2EE8allocateEllj";

}  // namespace

bool kdl_svd_binds_to_kdl() {
  void *kdl = dlopen("liborocos-kdl.so.1.5", RTLD_LAZY | RTLD_NOLOAD);
  if (kdl == nullptr) return true;  // not a shared KDL: nothing to interpose
  void *own = dlsym(kdl, kSvdAllocate);
  dlclose(kdl);
  // What KDL's own calls resolve to: the first definition in global order.
  void *global = dlsym(RTLD_DEFAULT, kSvdAllocate);
  return own == nullptr || global == nullptr || own == global;
}

struct KdlChain::Impl {
  KDL::Chain chain;
};

KdlChain::KdlChain(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KdlChain::~KdlChain() = default;

std::size_t KdlChain::joint_count() const {
  return impl_->chain.getNrOfJoints();
}

// Solvers are built per call: they only hold a reference to the chain, so
// this keeps KdlChain immutable and safe to share between threads.
void KdlChain::fk(rust::Slice<const double> q, rust::Slice<double> pose) const {
  if (pose.size() != 16) throw std::invalid_argument("pose buffer must hold 16");
  KDL::JntArray joints(impl_->chain.getNrOfJoints());
  fill_joints(q, joints);
  KDL::ChainFkSolverPos_recursive solver(impl_->chain);
  KDL::Frame f;
  const int rc = solver.JntToCart(joints, f);
  if (rc < 0) {
    throw std::runtime_error(std::string("KDL FK failed: ") +
                             solver.strError(rc));
  }
  frame_to_row_major(f, pose);
}

void KdlChain::jacobian(rust::Slice<const double> q,
                        rust::Slice<double> jac) const {
  const unsigned n = impl_->chain.getNrOfJoints();
  if (jac.size() != 6 * n) throw std::invalid_argument("jacobian buffer size");
  KDL::JntArray joints(n);
  fill_joints(q, joints);
  KDL::ChainJntToJacSolver solver(impl_->chain);
  KDL::Jacobian j(n);
  const int rc = solver.JntToJac(joints, j);
  if (rc < 0) {
    throw std::runtime_error(std::string("KDL Jacobian failed: ") +
                             solver.strError(rc));
  }
  for (unsigned r = 0; r < 6; ++r)
    for (unsigned c = 0; c < n; ++c) jac[r * n + c] = j(r, c);
}

std::unique_ptr<KdlChain> new_kdl_chain(rust::Slice<const double> dh,
                                        rust::Slice<const double> base,
                                        rust::Slice<const double> tool) {
  static const bool svd_ok = kdl_svd_binds_to_kdl();
  if (!svd_ok) {
    // Better an error than KDL's LMA aborting on an Eigen assertion later.
    throw std::runtime_error(
        "liborocos-kdl's Eigen::JacobiSVD symbols resolve to another library "
        "(libompl linked before liborocos-kdl?): link orocos-kdl first");
  }
  if (dh.size() == 0 || dh.size() % 4 != 0) {
    throw std::invalid_argument("DH table needs 4 values per joint");
  }
  auto impl = std::make_unique<KdlChain::Impl>();
  // Fixed segments carry no joint, so getNrOfJoints() counts DH rows only.
  impl->chain.addSegment(
      KDL::Segment("base", KDL::Joint(KDL::Joint::None),
                   frame_from_row_major(base)));
  for (std::size_t i = 0; i < dh.size() / 4; ++i) {
    const double a = dh[4 * i], alpha = dh[4 * i + 1], d = dh[4 * i + 2],
                 offset = dh[4 * i + 3];
    // Segment pose is Rz(q) * DH(a, alpha, d, offset) = Rz(q + offset) Tz(d)
    // Tx(a) Rx(alpha): the standard DH convention with a joint offset.
    impl->chain.addSegment(
        KDL::Segment("link" + std::to_string(i + 1),
                     KDL::Joint(KDL::Joint::RotZ),
                     KDL::Frame::DH(a, alpha, d, offset)));
  }
  impl->chain.addSegment(
      KDL::Segment("tool", KDL::Joint(KDL::Joint::None),
                   frame_from_row_major(tool)));
  return std::make_unique<KdlChain>(std::move(impl));
}

struct LmaSolver::Impl {
  Impl(const KDL::Chain &chain, const Eigen::Matrix<double, 6, 1> &weights,
       double eps, int max_iter)
      : lma(chain, weights, eps, max_iter),
        q_init(chain.getNrOfJoints()),
        q_out(chain.getNrOfJoints()) {}
  KDL::ChainIkSolverPos_LMA lma;
  KDL::JntArray q_init;
  KDL::JntArray q_out;
};

LmaSolver::LmaSolver(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LmaSolver::~LmaSolver() = default;

std::int32_t LmaSolver::solve(rust::Slice<const double> seed,
                              rust::Slice<const double> target,
                              rust::Slice<double> q_out) {
  fill_joints(seed, impl_->q_init);
  if (q_out.size() != impl_->q_out.rows()) {
    throw std::invalid_argument("q_out has the wrong size");
  }
  const KDL::Frame goal = frame_from_row_major(target);
  const int rc = impl_->lma.CartToJnt(impl_->q_init, goal, impl_->q_out);
  for (std::size_t i = 0; i < q_out.size(); ++i) q_out[i] = impl_->q_out(i);
  return rc;
}

std::int32_t LmaSolver::last_iterations() const {
  return impl_->lma.lastNrOfIter;
}

std::unique_ptr<LmaSolver> new_lma_solver(const KdlChain &chain,
                                          rust::Slice<const double> weights,
                                          double eps, std::int32_t max_iter) {
  if (weights.size() != 6) throw std::invalid_argument("LMA needs 6 weights");
  Eigen::Matrix<double, 6, 1> l;
  for (int i = 0; i < 6; ++i) l(i) = weights[i];
  return std::make_unique<LmaSolver>(
      std::make_unique<LmaSolver::Impl>(chain.impl().chain, l, eps, max_iter));
}

}  // namespace ompl_bridge
