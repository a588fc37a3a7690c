// Small dense strictly convex quadratic programs with inequality rows, by Goldfarb and
// Idnani's dual active-set method (the method of quadprog), for the cables' allocation.
#pragma once

#include <vector>

#include "fem/base/types.hpp"

namespace fem {

enum class QpStatus {
  solved = 0,
  infeasible = 1,       // the rows admit no point (the dual is unbounded)
  iteration_limit = 2,  // cycling on nearly dependent rows: the caller may try another solver
  not_convex = 3,       // G is not positive definite
};

struct QpSolution {
  QpStatus status = QpStatus::solved;
  VecX x;                   // the minimiser (when solved)
  std::vector<int> active;  // rows active at x, in the order they were added
  VecX multipliers;         // their Lagrange multipliers, >= 0
  int iterations = 0;       // rows added or dropped
};

// Minimises 1/2 x^T G x - a^T x subject to C^T x >= b (C: n x m, one column per row), G
// symmetric positive definite (its lower triangle is read). Row j counts as violated when
// c_j^T x - b_j < -tolerance x max(1, |b_j|, |c_j| |x|). A solution whose rows do not hold
// within a thousand times that (rounding on nearly dependent rows) is reported as
// `iteration_limit`, for the caller to try another solver.
QpSolution solve_dense_qp(ConstRef<MatX> G, ConstRef<VecX> a, ConstRef<MatX> C, ConstRef<VecX> b,
                          double tolerance = 1e-12);

}  // namespace fem
