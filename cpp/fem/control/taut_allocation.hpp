// The taut-cable allocation QP (docs/control.md, "Allocation"): cable increments that give the
// requested effector motion within displacement, rate and tension limits, set up and solved in one
// call.
#pragma once

#include <vector>

#include "fem/base/types.hpp"
#include "fem/linalg/dense_qp.hpp"

namespace fem {

struct TautAllocationProblem {
  MatX jacobian;  // J, n_e x n (m of effector per m of cable)
  VecX request;   // v, n_e (m)
  VecX lo, hi;    // bounds of the increment (m), +-inf where there is none
  // Tautness: predicted tension + Waa^-1 increment >= min_tension (omitted when `taut` is off).
  bool taut = false;
  VecX tension;     // lambda, n (N)
  MatX compliance;  // Waa, n x n (m/N)
  double min_tension = 0.0;
  double regularization = 1e-6;  // epsilon relative to |J|^2
  double rcond = 1e-6;           // J's singular values below rcond x the largest count as zero
};

struct TautAllocation {
  QpStatus status = QpStatus::solved;
  VecX increment;                // (m), when solved
  std::vector<int> active_rows;  // rows active at the solution (the row order of the docs)
  VecX predicted_tension;        // lambda + Waa^-1 increment (N), when taut
  double residual = 0.0;         // |J increment - v| (m)
  int iterations = 0;
};

// Throws InputError on inconsistent sizes, non-finite input or a singular Waa.
TautAllocation allocate_taut(const TautAllocationProblem& problem);

}  // namespace fem
