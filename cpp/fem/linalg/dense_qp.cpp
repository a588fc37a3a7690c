#include "fem/linalg/dense_qp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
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
  int most_violated(double tolerance, const std::vector<char>& is_active) const {
    const VecX slack = normals.transpose() * y - rhs;
    const double limit = -tolerance * std::max(1.0, y.norm());
    int worst = -1;
    double worst_distance = limit;
    for (Eigen::Index j = 0; j < normals.cols(); ++j) {
      if (is_active[j]) continue;
      const double norm = normals.col(j).norm();
      if (norm == 0.0) {
        if (slack[j] < limit) return static_cast<int>(j);  // 0 >= b fails: infeasible below
        continue;
      }
      const double distance = slack[j] / norm;
      if (distance < worst_distance) worst_distance = distance, worst = static_cast<int>(j);
    }
    return worst;
  }
};

}  // namespace

QpSolution solve_dense_qp(ConstRef<MatX> G, ConstRef<VecX> a, ConstRef<MatX> C, ConstRef<VecX> b,
                          double tolerance) {
  QpSolution out;
  const Eigen::LLT<MatX> llt(G);
  if (llt.info() != Eigen::Success) {
    out.status = QpStatus::not_convex;
    return out;
  }
  const MatX normals = llt.matrixL().solve(C);
  const VecX rhs = b;
  DualActiveSet s{normals, rhs, llt.matrixL().solve(a), {}, VecX(0)};
  std::vector<char> is_active(static_cast<size_t>(C.cols()), 0);
  const int max_iterations = 10 * static_cast<int>(C.cols() + G.rows()) + 50;
  VecX z, r;
  for (int p; (p = s.most_violated(tolerance, is_active)) >= 0;) {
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
      s.u -= t * r;
      u_p += t;
      if (t == t_full) {
        s.active.push_back(p);
        s.u.conservativeResize(s.u.size() + 1);
        s.u[s.u.size() - 1] = u_p;
        is_active[static_cast<size_t>(p)] = 1;
        added = true;
      } else {
        is_active[static_cast<size_t>(s.active[static_cast<size_t>(k)])] = 0;
        s.drop(k);
      }
    }
  }
  out.x = llt.matrixU().solve(s.y);
  out.active = s.active;
  out.multipliers = s.u;
  return out;
}

}  // namespace fem
