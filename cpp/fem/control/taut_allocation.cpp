#include "fem/control/taut_allocation.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "fem/base/errors.hpp"

namespace fem {
namespace {

void check(const TautAllocationProblem& p) {
  const Eigen::Index n = p.jacobian.cols();
  require(n > 0, "the allocation needs at least one cable (the Jacobian has no column)");
  require(p.request.size() == p.jacobian.rows(), "request must have one entry per Jacobian row");
  require(p.lo.size() == n && p.hi.size() == n, "increment bounds must have one entry per cable");
  require(p.jacobian.allFinite() && p.request.allFinite(), "jacobian and request must be finite");
  require(!p.lo.array().isNaN().any() && !p.hi.array().isNaN().any(),
          "increment bounds lo and hi must not be NaN");
  require(!(p.lo.array() > p.hi.array()).any(), "increment bounds must have lo <= hi");
  if (!p.taut) return;
  require(p.tension.size() == n && p.compliance.rows() == n && p.compliance.cols() == n,
          "tension and actuator compliance must have one entry / row per cable");
  require(p.tension.allFinite() && p.compliance.allFinite() && std::isfinite(p.min_tension),
          "tension, actuator compliance and min_tension must be finite");
}

// J+ v (the QP's scale): J^T (J J^T)^-1 v, or the SVD's where J is near singular; and the
// largest eigenvalue of J J^T (|J|^2, for the regularisation).
VecX minimum_norm(const MatX& j, const VecX& v, double rcond, double& largest) {
  largest = 0.0;
  if (j.rows() == 0) return VecX::Zero(j.cols());
  const MatX jjt = j * j.transpose();
  const Eigen::SelfAdjointEigenSolver<MatX> eig(jjt, Eigen::EigenvaluesOnly);
  const VecX& values = eig.eigenvalues();  // ascending
  largest = values[values.size() - 1];
  if (values[0] > rcond * rcond * largest && largest > 0.0) {
    return j.transpose() * jjt.llt().solve(v);
  }
  Eigen::JacobiSVD<MatX> svd(j, Eigen::ComputeThinU | Eigen::ComputeThinV);
  svd.setThreshold(rcond);
  return svd.solve(v);
}

// The QP's rows C^T x >= b in scaled variables x = increment / scale: each cable's finite
// lower then upper bound, then one tension row per cable (normalised to unit length).
void rows(const TautAllocationProblem& p, const MatX& stiffness, double scale, MatX& c, VecX& b) {
  const Eigen::Index n = p.jacobian.cols();
  Eigen::Index m = 0;
  for (Eigen::Index i = 0; i < n; ++i) m += std::isfinite(p.lo[i]) + std::isfinite(p.hi[i]);
  const Eigen::Index n_box = m;
  if (p.taut) m += n;
  c = MatX::Zero(n, m);
  b.resize(m);
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isfinite(p.lo[i])) c(i, k) = 1.0, b[k++] = p.lo[i] / scale;
    if (std::isfinite(p.hi[i])) c(i, k) = -1.0, b[k++] = -p.hi[i] / scale;
  }
  if (!p.taut) return;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double norm = stiffness.row(i).norm();
    c.col(n_box + i) = stiffness.row(i).transpose() * (scale / norm);
    b[n_box + i] = (p.min_tension - p.tension[i]) / norm;
  }
}

}  // namespace

TautAllocation allocate_taut(const TautAllocationProblem& p) {
  check(p);
  MatX stiffness;
  if (p.taut) {
    const Eigen::FullPivLU<MatX> lu(p.compliance);
    require(lu.isInvertible(), "state.actuator_compliance (Waa) is singular");
    stiffness = lu.inverse();
  }
  double largest = 0.0;
  const VecX shortest = minimum_norm(p.jacobian, p.request, p.rcond, largest);
  // Scaled to the size of what is asked, so that the QP is O(1) whatever the units.
  double scale = shortest.size() ? shortest.cwiseAbs().maxCoeff() : 0.0;
  if (p.taut) {
    const VecX need = (p.min_tension - p.tension.array()).max(0.0).matrix();
    scale = std::max(scale, (p.compliance * need).cwiseAbs().maxCoeff());
  }
  scale = std::max(scale, 1e-12);
  MatX g = p.jacobian.transpose() * p.jacobian;
  g.diagonal().array() += p.regularization * std::max(largest, 1e-12);
  const VecX a = p.jacobian.transpose() * p.request / scale;
  MatX c;
  VecX b;
  rows(p, stiffness, scale, c, b);
  const QpSolution qp = solve_dense_qp(g, a, c, b);
  TautAllocation out;
  out.status = qp.status;
  out.iterations = qp.iterations;
  if (qp.status != QpStatus::solved) return out;
  out.increment = qp.x * scale;
  out.active_rows = qp.active;
  out.residual = (p.jacobian * out.increment - p.request).norm();
  if (p.taut) out.predicted_tension = p.tension + stiffness * out.increment;
  return out;
}

}  // namespace fem
