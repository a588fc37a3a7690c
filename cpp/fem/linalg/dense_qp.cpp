#include "fem/linalg/dense_qp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>

namespace fem {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The problem in y = L^T x (G = L L^T): minimise 1/2 |y|^2 - a~^T y subject to N^T y >= b,
// N = L^-1 C. Its active set's directions come from a QR factorisation of the active normals,
// recomputed at every change: at a few dozen rows that costs less than updating it.
struct DualActiveSet {
  const MatX& normals;  // N, n x m
  const VecX& rhs;      // b
  VecX y;
  std::vector<int> active;
  VecX u;  // multipliers of the active rows

  // Primal direction z (the part of row p's normal off the active rows' span) and dual
  // direction r (how the active multipliers change per unit of row p's multiplier).
  void directions(int p, VecX& z, VecX& r) const {
    const Eigen::Index n = normals.rows(), q = static_cast<Eigen::Index>(active.size());
    if (q == 0) {
      z = normals.col(p);
      r.resize(0);
      return;
    }
    MatX na(n, q);
    for (Eigen::Index k = 0; k < q; ++k) na.col(k) = normals.col(active[k]);
    const Eigen::HouseholderQR<MatX> qr(na);
    const MatX Q = qr.householderQ();
    const VecX d = Q.transpose() * normals.col(p);
    z = Q.rightCols(n - q) * d.tail(n - q);
    r = qr.matrixQR().topLeftCorner(q, q).triangularView<Eigen::Upper>().solve(d.head(q));
  }

  void drop(Eigen::Index k) {
    active.erase(active.begin() + k);
    const Eigen::Index q = u.size();
    u.segment(k, q - k - 1) = u.tail(q - k - 1).eval();
    u.conservativeResize(q - 1);
  }

  // The most violated inactive row, or -1 when every row holds within the tolerance.
  int most_violated(const std::vector<char>& is_active, const VecX& slack,
                    const VecX& allowed) const {
    int worst = -1;
    double worst_distance = 0.0;
    for (Eigen::Index j = 0; j < normals.cols(); ++j) {
      if (is_active[j] || slack[j] >= -allowed[j]) continue;
      // the largest distance outside its row (in x: slack / |c_j|) goes in first
      const double distance = slack[j] / std::max(column_norms[j], 1e-300);
      if (worst < 0 || distance < worst_distance) worst_distance = distance, worst = int(j);
    }
    return worst;
  }
  const VecX& column_norms;  // |c_j|
};

}  // namespace

QpSolution solve_dense_qp(ConstRef<MatX> G, ConstRef<VecX> a, ConstRef<MatX> C, ConstRef<VecX> b,
                          double tolerance) {
  QpSolution out;
  // G / g and a / g have the same minimiser, g the largest diagonal entry: the factor and the
  // normals L^-1 C stay O(|C|) however small or large G is (the multipliers scale by 1 / g).
  const double g = G.rows() > 0 ? G.diagonal().maxCoeff() : 0.0;
  if (!(g > 0.0) || !std::isfinite(g)) {
    out.status = QpStatus::not_convex;
    return out;
  }
  const Eigen::LLT<MatX> llt(G / g);
  if (llt.info() != Eigen::Success) {
    out.status = QpStatus::not_convex;
    return out;
  }
  const MatX normals = llt.matrixL().solve(C);
  const VecX rhs = b;
  const VecX column_norms = C.colwise().norm().transpose();
  DualActiveSet s{normals, rhs, llt.matrixL().solve(a / g), {}, VecX(0), column_norms};
  std::vector<char> is_active(static_cast<size_t>(C.cols()), 0);
  const int max_iterations = 10 * static_cast<int>(C.cols() + G.rows()) + 50;
  VecX z, r, x, slack, allowed;
  // Row j holds when c_j^T x - b_j >= -tolerance x max(1, |b_j|, |c_j| |x|): relative to the
  // sizes in the product, in x (in y a small G would shrink it: |L^-1 c_j| grows as G shrinks).
  const auto residuals = [&](double factor) {
    x = llt.matrixU().solve(s.y);  // x = L^-T y
    slack = C.transpose() * x - b;
    allowed = (factor * tolerance) * b.cwiseAbs().cwiseMax(column_norms * x.norm()).cwiseMax(1.0);
  };
  for (int p; residuals(1.0), (p = s.most_violated(is_active, slack, allowed)) >= 0;) {
    double u_p = 0.0;  // row p's multiplier as it enters
    for (bool added = false; !added;) {
      if (++out.iterations > max_iterations) {
        out.status = QpStatus::iteration_limit;
        return out;
      }
      s.directions(p, z, r);
      // Partial step: the largest that keeps the active multipliers >= 0 (row k then leaves).
      double t_partial = kInf;
      Eigen::Index k = -1;
      for (Eigen::Index j = 0; j < r.size(); ++j) {
        if (r[j] > 0.0 && s.u[j] / r[j] < t_partial) t_partial = s.u[j] / r[j], k = j;
      }
      // Full step: the one that makes row p hold; none when its normal is in the active span.
      const double ztn = z.squaredNorm();
      const bool in_span = ztn <= 1e-14 * normals.col(p).squaredNorm();
      const double t_full = in_span ? kInf : -(normals.col(p).dot(s.y) - rhs[p]) / ztn;
      const double t = std::min(t_partial, t_full);
      if (t == kInf) {
        out.status = QpStatus::infeasible;
        return out;
      }
      if (!in_span) s.y += t * z;
      s.u = (s.u - t * r).cwiseMax(0.0);  // rounding must not leave a multiplier below 0
      u_p += t;
      if (t == t_full) {
        s.active.push_back(p);
        s.u.conservativeResize(s.u.size() + 1);
        s.u[s.u.size() - 1] = u_p;
        is_active[static_cast<size_t>(p)] = 1;
        added = true;
      } else {  // row k's multiplier reached 0: it leaves
        is_active[static_cast<size_t>(s.active[static_cast<size_t>(k)])] = 0;
        s.drop(k);
      }
    }
  }
  // Every row holds at x within a thousand times the tolerance, active ones included (a
  // safety net for rounding on nearly dependent rows).
  residuals(1e3);
  if (((slack + allowed).array() < 0.0).any()) {
    out.status = QpStatus::iteration_limit;
    return out;
  }
  out.x = x;
  out.active = s.active;
  out.multipliers = s.u * g;
  return out;
}

}  // namespace fem
