// The reduced-order model: the corotational FEM projected onto a basis V (u = V q) and
// hyper-reduced to a weighted subset of elements (ECSW). Online cost depends on the number of
// modes and of sampled elements only, never on the mesh.
//
// Each sampled element e carries the constant map A_e (9 x r, vec F = vec I + A_e q) and a
// weight w_e V_e; its reduced force is w_e V_e A_e^T vec P and its reduced tangent
// w_e V_e A_e^T C A_e, with C the element law's tangent in the 9-dim space of dF
// (corotational_twist). Cables and effectors are embedded points p = p_rest + B q.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "fem/corotational.hpp"
#include "fem/types.hpp"

namespace fem {

struct ReducedCable {
  std::string name;
  Vec3 pull_point = Vec3::Zero();
  Points attach_rest;            // 3 x k rest positions of the attachment points (m)
  std::vector<MatX> attach_map;  // k maps (3 x r): p_j = attach_rest_j + B_j q
  double rest_length = 0.0;      // m
  double max_displacement = 0.0;
};

struct ReducedModel {
  int modes = 0;
  int n_elements = 0;           // sampled elements
  Eigen::VectorXi element_ids;  // their indices in the mesh (for error messages)
  double mu = 0.0, lambda = 0.0;
  MatX element_maps;     // 9 x (modes * n_elements): A_e in columns [e r, (e + 1) r)
  VecX element_weights;  // w_e V_e (m^3)
  VecX gravity;          // V^T f_gravity (reduced, N m)
  MatX K_const;          // sum_e w_e V_e 2 mu A_e^T A_e: the constant part of the tangent
  std::vector<ReducedCable> cables;
  Points effector_rest;  // 3 x n_effectors
  MatX effector_map;     // (3 n_effectors) x modes

  int n_actuators() const { return static_cast<int>(cables.size()); }
  int n_effector_dofs() const { return static_cast<int>(effector_map.rows()); }
};

// Checks sizes and finiteness (InputError naming the array) and derives K_const.
ReducedModel build_reduced_model(ReducedModel spec);

struct ReducedSettings {
  double rtol = 1e-8;       // relative force residual and cable gap (of the rest length)
  int max_iterations = 30;  // Newton iterations per solve
  int max_bisections = 8;   // retries through intermediate commands
  TangentKind tangent = TangentKind::Consistent;
};

struct ReducedStats {
  int iterations = 0;
  int bisections = 0;
  double residual = 0.0;    // relative force residual at the end
  double constraint = 0.0;  // largest cable gap / rest length at the end
  bool tangent_consistent = true;
};

struct ReducedState {
  explicit ReducedState(std::shared_ptr<const ReducedModel> model);

  std::shared_ptr<const ReducedModel> model;
  ReducedSettings settings;
  ReducedStats stats;

  VecX q;                                    // reduced coordinates (m)
  std::vector<Eigen::Quaterniond> rotation;  // warm starts of the sampled elements' polar R
  std::vector<char> force_mode;              // per cable: tension commanded instead of shortening
  VecX delta_cmd, lambda_cmd;                // commands (m, N)
  VecX delta, lambda;                        // current shortening and tension
  VecX effector;                             // (3 n_effectors)
  MatX Ha;                                   // d delta / dq (n_a x r)
  std::vector<MatX> cable_hessian;           // d^2 L / dq^2 per cable (r x r)
  VecX f_int;                                // reduced internal force
  MatX K;                  // elastic tangent at q without the cables (lower triangle)
  bool evaluated = false;  // f_int, K, Ha, cable_hessian are those of q
  MatX Waa, Wea, J;        // at the last equilibrium

  // Scratch of the element loop: Z_e and c_e Z_e stacked (4 m x r).
  MatX Z, Zc;
};

// Rest shape (q = 0), zero commands and tensions, no solve.
void reduced_reset(const ReducedModel& m, ReducedState& st);

// Absolute cable shortenings (m); solves equilibrium with unilateral cables (a cable pulls,
// never pushes) and updates Waa, Wea, J. On failure the state stays at the last equilibrium.
void reduced_set_cable_displacement(const ReducedModel& m, ReducedState& st, const VecX& delta);

// Cable tensions (N, >= 0); solves equilibrium.
void reduced_set_cable_force(const ReducedModel& m, ReducedState& st, const VecX& tension);

}  // namespace fem
