#include "fem/reduced.hpp"

#include <Eigen/Cholesky>
#include <cmath>

#include "fem/cable_commands.hpp"
#include "fem/errors.hpp"
#include "fem/lcp.hpp"
#include "fem/rotation.hpp"

namespace fem {
namespace {

using Vec9 = Eigen::Matrix<double, 9, 1>;

void check_finite(const MatX& a, const std::string& what) {
  if (!a.allFinite()) throw InputError("reduced model: " + what + " must be finite");
}

// Forces (and, with `tangent`, the elastic tangent) of the sampled elements at q. Returns the
// first inverted element (det F <= 0), or -1.
//
// The tangent is K_const + sum_e Z_e^T c_e Z_e with Z_e = g_e^T A_e (4 x r: the projections of
// vec R and vec R[e_k]x) and c_e = w_e V_e diag(lambda, D_e). Z and c Z are stacked as
// (4 m x r) columns, so each entry of K is one contiguous dot product; only the lower
// triangle is formed (what the Cholesky factorisation reads). Every product here has a
// fixed inner size or is a dot product: none goes through Eigen's OpenMP-parallel GEMM,
// which stalls for milliseconds on a loaded machine.
int evaluate_elements(const ReducedModel& m, ReducedState& st, const VecX& q, bool tangent,
                      TangentKind kind) {
  const int r = m.modes;
  st.f_int.setZero(r);
  Vec9 vec_identity;
  vec_identity << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  Mat3 twist[3];
  for (int k = 0; k < 3; ++k) twist[k] = cross_matrix(Vec3::Unit(k));
  for (int e = 0; e < m.n_elements; ++e) {
    // A_e column by column as fixed-size 9-vectors (vectorised, no dynamic GEMV calls).
    const double* A = m.element_maps.data() + static_cast<Eigen::Index>(e) * r * 9;
    auto col = [A](int j) { return Eigen::Map<const Vec9>(A + 9 * j); };
    Vec9 f = vec_identity;
    for (int j = 0; j < r; ++j) f.noalias() += q[j] * col(j);
    const Eigen::Map<const Mat3> F(f.data());
    Mat3 R;
    if (!polar_rotation(F, st.rotation[e], R)) return e;
    const Mat3 P = corotational_stress(F, R, m.mu, m.lambda);
    const double wv = m.element_weights[e];
    const Vec9 wP = wv * Eigen::Map<const Vec9>(P.data());
    for (int j = 0; j < r; ++j) st.f_int[j] += col(j).dot(wP);
    if (!tangent) continue;
    bool projected = false;
    const Mat3 D = corotational_twist(F, R, m.mu, m.lambda, kind, projected);
    Eigen::Matrix<double, 4, 9> gt;
    gt.row(0) = Eigen::Map<const Vec9>(R.data()).transpose();
    for (int k = 0; k < 3; ++k) {
      const Mat3 t = R * twist[k];
      gt.row(k + 1) = Eigen::Map<const Vec9>(t.data()).transpose();
    }
    Eigen::Matrix4d c = Eigen::Matrix4d::Zero();
    c(0, 0) = m.lambda * wv;
    c.block<3, 3>(1, 1) = wv * D;
    for (int j = 0; j < r; ++j) {
      const Vec4 z = gt * col(j);
      st.Z.block<4, 1>(4 * e, j) = z;
      st.Zc.block<4, 1>(4 * e, j).noalias() = c * z;
    }
  }
  if (tangent) {
    st.K = m.K_const;
    for (int j = 0; j < r; ++j) {
      for (int i = j; i < r; ++i) st.K(i, j) += st.Z.col(i).dot(st.Zc.col(j));
    }
  }
  return -1;
}

// det F of sampled element e at q (for the error naming it).
double element_det(const ReducedModel& m, const VecX& q, int e) {
  Vec9 f;
  f << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  f.noalias() += m.element_maps.middleCols(static_cast<Eigen::Index>(e) * m.modes, m.modes) * q;
  return Eigen::Map<const Mat3>(f.data()).determinant();
}

// Cable shortenings, their derivatives Ha and the polyline Hessians at q; effector positions.
void evaluate_points(const ReducedModel& m, ReducedState& st, const VecX& q) {
  const int r = m.modes;
  for (int c = 0; c < m.n_actuators(); ++c) {
    const ReducedCable& cable = m.cables[c];
    Vec3 prev = cable.pull_point;
    MatX prev_map = MatX::Zero(3, r);
    double length = 0.0;
    auto grad = st.Ha.row(c);
    grad.setZero();
    MatX& hess = st.cable_hessian[c];
    hess.setZero(r, r);
    for (size_t j = 0; j < cable.attach_map.size(); ++j) {
      const Vec3 p = cable.attach_rest.col(j) + cable.attach_map[j] * q;
      const Vec3 d = p - prev;
      const double len = d.norm();
      const MatX dmap = cable.attach_map[j] - prev_map;  // d(p - prev)/dq
      if (len > 0) {
        const Vec3 u = d / len;
        grad.noalias() -= u.transpose() * dmap;  // delta = L0 - L
        const Mat3 proj = (Mat3::Identity() - u * u.transpose()) / len;
        hess.noalias() += dmap.transpose() * (proj * dmap);
      }
      length += len;
      prev = p;
      prev_map = cable.attach_map[j];
    }
    st.delta[c] = cable.rest_length - length;
  }
  for (int k = 0; k < m.effector_rest.cols(); ++k) {
    st.effector.segment<3>(3 * k) =
        m.effector_rest.col(k) + m.effector_map.middleRows(3 * k, 3) * q;
  }
}

// Tangent with the cables' geometric stiffness at the current tensions, factorised; falls back
// to SOFA's tangent (PSD) if the consistent one is indefinite.
Eigen::LLT<MatX> factor_tangent(const ReducedModel& m, ReducedState& st) {
  auto assemble = [&]() {
    MatX Kt = st.K;
    for (int c = 0; c < m.n_actuators(); ++c) {
      if (st.lambda[c] != 0) Kt.noalias() += st.lambda[c] * st.cable_hessian[c];
    }
    return Kt;
  };
  Eigen::LLT<MatX> llt(assemble());
  st.stats.tangent_consistent = st.settings.tangent != TangentKind::FixedRotation;
  if (llt.info() != Eigen::Success && st.settings.tangent != TangentKind::FixedRotation) {
    evaluate_elements(m, st, st.q, true, TangentKind::FixedRotation);
    llt.compute(assemble());
    st.stats.tangent_consistent = false;
  }
  if (llt.info() != Eigen::Success) {
    throw ConvergenceError("reduced model: the tangent stiffness is not positive definite", 0);
  }
  return llt;
}

struct Measure {
  double residual, constraint;
};

Measure measure(const ReducedModel& m, const ReducedState& st, VecX& residual) {
  VecX ext = m.gravity;
  ext.noalias() += st.Ha.transpose() * st.lambda;
  residual = ext - st.f_int;
  const double ref = std::max(ext.norm(), 1e-300);
  double worst = 0.0;
  for (int c = 0; c < m.n_actuators(); ++c) {
    if (st.force_mode[c]) continue;
    const double gap = st.delta[c] - st.delta_cmd[c];
    const double v = st.lambda[c] > 0 ? std::abs(gap) : std::max(0.0, -gap);
    worst = std::max(worst, v / m.cables[c].rest_length);
  }
  return {residual.norm() / ref, worst};
}

// New tensions of a linearised step: LCP for the displacement cables, commands for the others.
VecX step_tensions(const ReducedModel& m, ReducedState& st, const MatX& W, const VecX& dq0) {
  const int na = m.n_actuators();
  VecX lam(na);
  int disp[kMaxCables];
  int k = 0;
  for (int c = 0; c < na; ++c) {
    if (st.force_mode[c]) {
      lam[c] = st.lambda_cmd[c];
    } else {
      disp[k++] = c;
    }
  }
  if (k == 0) return lam;
  const VecX lin = st.delta + st.Ha * dq0;  // shortening with zero displacement-cable tension
  MatX Wd(k, k);
  VecX b(k);
  SmallVec l(k);
  std::vector<char> active(k);
  for (int i = 0; i < k; ++i) {
    const int ci = disp[i];
    b[i] = lin[ci] - st.delta_cmd[ci];
    for (int c = 0; c < na; ++c) {
      if (st.force_mode[c]) b[i] += W(ci, c) * st.lambda_cmd[c];
    }
    for (int j = 0; j < k; ++j) Wd(i, j) = W(ci, disp[j]);
    active[i] = st.lambda[ci] > 0;
  }
  if (solve_lcp(Wd, b, l, active) < 0) {
    throw InfeasibleCommandError(
        concat("the cable commands have no equilibrium in the reduced model: the compliance of "
               "the taut cables is singular, first cable ",
               disp[0], " '", m.cables[disp[0]].name, "'"),
        disp[0]);
  }
  for (int i = 0; i < k; ++i) lam[disp[i]] = l[i];
  return lam;
}

void update_compliance(const ReducedModel& m, ReducedState& st) {
  const Eigen::LLT<MatX> llt = factor_tangent(m, st);
  const MatX Y = llt.solve(st.Ha.transpose());  // K^-1 Ha^T
  st.Waa = st.Ha * Y;
  st.Wea = m.effector_map * Y;
  const Eigen::LDLT<MatX> waa(st.Waa);
  st.J = waa.solve(st.Wea.transpose()).transpose();
}

// Newton's method with the cables' complementarity from the current state.
void newton(const ReducedModel& m, ReducedState& st) {
  const TangentKind kind = st.settings.tangent;
  VecX residual;
  for (int c = 0; c < m.n_actuators(); ++c) {
    if (st.force_mode[c]) st.lambda[c] = st.lambda_cmd[c];
  }
  if (!st.evaluated) {
    const int bad = evaluate_elements(m, st, st.q, true, kind);
    if (bad >= 0) {
      throw InvertedElementError(m.element_ids[bad], element_det(m, st.q, bad),
                                 "in the reduced start state");
    }
    evaluate_points(m, st, st.q);
    st.evaluated = true;
  }
  for (int it = 0;; ++it) {
    const Measure now = measure(m, st, residual);
    st.stats.residual = now.residual;
    st.stats.constraint = now.constraint;
    st.stats.iterations = it;
    if (now.residual <= st.settings.rtol && now.constraint <= st.settings.rtol) return;
    if (it >= st.settings.max_iterations) {
      throw ConvergenceError(concat("reduced model: no equilibrium after ", it,
                                    " Newton iterations (relative residual ", now.residual,
                                    ", cable gap ", now.constraint, ")"),
                             it);
    }
    const Eigen::LLT<MatX> llt = factor_tangent(m, st);
    const VecX dq0 = llt.solve(m.gravity - st.f_int);
    const MatX Y = llt.solve(st.Ha.transpose());
    const MatX W = st.Ha * Y;
    const VecX lam = step_tensions(m, st, W, dq0);
    const VecX dq = dq0 + Y * lam;
    const VecX q0 = st.q;
    const std::vector<Eigen::Quaterniond> rot0 = st.rotation;
    st.evaluated = false;
    double alpha = 1.0;
    int halvings = 0;
    for (;; ++halvings) {
      st.q = q0 + alpha * dq;
      const int inverted = evaluate_elements(m, st, st.q, true, kind);
      if (inverted < 0) break;
      st.rotation = rot0;
      if (halvings == 10) {
        const double det = element_det(m, st.q, inverted);
        st.q = q0;
        throw InvertedElementError(m.element_ids[inverted], det,
                                   concat("in reduced Newton iteration ", it));
      }
      alpha *= 0.5;
    }
    st.lambda = lam;
    evaluate_points(m, st, st.q);
    st.evaluated = true;
  }
}

struct Snapshot {
  VecX q, delta, lambda, delta_cmd, lambda_cmd, effector;
  std::vector<Eigen::Quaterniond> rotation;
  std::vector<char> force_mode;
  MatX Ha, K, Waa, Wea, J;
  std::vector<MatX> cable_hessian;
};

Snapshot save(const ReducedState& st) {
  return {st.q,        st.delta,    st.lambda,     st.delta_cmd,    st.lambda_cmd,
          st.effector, st.rotation, st.force_mode, st.Ha,           st.K,
          st.Waa,      st.Wea,      st.J,          st.cable_hessian};
}

void restore(ReducedState& st, const Snapshot& s) {
  st.q = s.q;
  st.delta = s.delta;
  st.lambda = s.lambda;
  st.delta_cmd = s.delta_cmd;
  st.lambda_cmd = s.lambda_cmd;
  st.effector = s.effector;
  st.rotation = s.rotation;
  st.force_mode = s.force_mode;
  st.Ha = s.Ha;
  st.K = s.K;
  st.Waa = s.Waa;
  st.Wea = s.Wea;
  st.J = s.J;
  st.cable_hessian = s.cable_hessian;
  st.evaluated = false;
}

// Solves for the commands in st (targets), retrying through intermediate commands from the
// last equilibrium; restores it if every attempt fails.
void solve(const ReducedModel& m, ReducedState& st) {
  const Snapshot start = save(st);
  const VecX d_to = st.delta_cmd, l_to = st.lambda_cmd;
  const std::vector<char> modes = st.force_mode;
  // Start commands: the last equilibrium's shortening/tension where a cable changes mode.
  VecX d_from = start.delta_cmd, l_from = start.lambda_cmd;
  for (int c = 0; c < m.n_actuators(); ++c) {
    if (modes[c] != start.force_mode[c]) {
      d_from[c] = start.delta[c];
      l_from[c] = start.lambda[c];
    }
  }
  for (int level = 0;; ++level) {
    const int pieces = 1 << level;
    try {
      for (int i = 1; i <= pieces; ++i) {
        const double t = static_cast<double>(i) / pieces;
        st.delta_cmd = d_from + t * (d_to - d_from);
        st.lambda_cmd = l_from + t * (l_to - l_from);
        newton(m, st);
      }
      st.stats.bisections = level;
      update_compliance(m, st);
      return;
    } catch (const InfeasibleCommandError&) {
      restore(st, start);
      throw;
    } catch (const Error&) {
      restore(st, start);
      if (level >= st.settings.max_bisections) throw;
      st.force_mode = modes;
    }
  }
}

void check_commands(const ReducedModel& m, const ReducedState& st) {
  for (int c = 0; c < m.n_actuators(); ++c) {
    const ReducedCable& cable = m.cables[c];
    check_cable_command(c, cable.name, st.force_mode[c], st.delta_cmd[c], st.lambda_cmd[c],
                        cable.max_displacement, cable.rest_length);
  }
}

void command(const ReducedModel& m, ReducedState& st, const VecX& value, bool force) {
  if (value.size() != m.n_actuators()) {
    throw InputError(concat("expected ", m.n_actuators(), " cable commands, got ", value.size()));
  }
  const VecX d0 = st.delta_cmd, l0 = st.lambda_cmd;
  const std::vector<char> modes0 = st.force_mode;
  for (int c = 0; c < m.n_actuators(); ++c) {
    st.force_mode[c] = force;
    (force ? st.lambda_cmd : st.delta_cmd)[c] = value[c];
  }
  try {
    check_commands(m, st);
  } catch (const Error&) {
    st.delta_cmd = d0;
    st.lambda_cmd = l0;
    st.force_mode = modes0;
    throw;
  }
  solve(m, st);
}

}  // namespace

ReducedModel build_reduced_model(ReducedModel s) {
  const int r = s.modes;
  if (r < 1) throw InputError("reduced model: needs at least one mode");
  if (s.element_maps.rows() != 9 ||
      s.element_maps.cols() != static_cast<Eigen::Index>(r) * s.n_elements) {
    throw InputError("reduced model: element maps must be (n_elements, 9, modes)");
  }
  if (s.element_weights.size() != s.n_elements) {
    throw InputError("reduced model: one weight per sampled element");
  }
  if (s.element_ids.size() != s.n_elements) {
    throw InputError("reduced model: one mesh index per sampled element");
  }
  if (s.gravity.size() != r)
    throw InputError("reduced model: gravity must have one entry per mode");
  if (s.effector_map.cols() != r || s.effector_map.rows() != 3 * s.effector_rest.cols()) {
    throw InputError("reduced model: effector map must be (3 n_effectors, modes)");
  }
  if (s.n_actuators() > kMaxCables) throw InputError("reduced model: too many cables");
  check_finite(s.element_maps, "element maps");
  check_finite(s.element_weights, "element weights");
  check_finite(s.gravity, "the gravity load");
  check_finite(s.effector_map, "effector maps");
  for (const ReducedCable& c : s.cables) {
    if (c.attach_map.empty() ||
        static_cast<Eigen::Index>(c.attach_map.size()) != c.attach_rest.cols()) {
      throw InputError("reduced model: cable '" + c.name + "' needs one map per attachment");
    }
    for (const MatX& b : c.attach_map) {
      if (b.rows() != 3 || b.cols() != r) {
        throw InputError("reduced model: cable '" + c.name + "' maps must be (3, modes)");
      }
      check_finite(b, "cable '" + c.name + "' maps");
    }
    if (!(c.rest_length > 0)) throw InputError("reduced model: cable '" + c.name + "' rest length");
  }
  s.K_const.setZero(r, r);
  for (int e = 0; e < s.n_elements; ++e) {
    const auto A = s.element_maps.middleCols(static_cast<Eigen::Index>(e) * r, r);
    s.K_const.noalias() += (2.0 * s.mu * s.element_weights[e]) * (A.transpose() * A);
  }
  return s;
}

ReducedState::ReducedState(std::shared_ptr<const ReducedModel> m) : model(std::move(m)) {
  reduced_reset(*model, *this);
}

void reduced_reset(const ReducedModel& m, ReducedState& st) {
  const int r = m.modes, na = m.n_actuators();
  st.q.setZero(r);
  st.rotation.assign(m.n_elements, Eigen::Quaterniond::Identity());
  st.force_mode.assign(na, 0);
  st.delta_cmd.setZero(na);
  st.lambda_cmd.setZero(na);
  st.delta.setZero(na);
  st.lambda.setZero(na);
  st.effector.setZero(m.n_effector_dofs());
  st.Ha.setZero(na, r);
  st.cable_hessian.assign(na, MatX::Zero(r, r));
  st.Z.setZero(4 * m.n_elements, r);
  st.Zc.setZero(4 * m.n_elements, r);
  st.Waa.setZero(na, na);
  st.Wea.setZero(m.n_effector_dofs(), na);
  st.J.setZero(m.n_effector_dofs(), na);
  st.stats = ReducedStats{};
  evaluate_elements(m, st, st.q, true, st.settings.tangent);
  evaluate_points(m, st, st.q);
  st.evaluated = true;
}

void reduced_set_cable_displacement(const ReducedModel& m, ReducedState& st, const VecX& delta) {
  command(m, st, delta, false);
}

void reduced_set_cable_force(const ReducedModel& m, ReducedState& st, const VecX& tension) {
  command(m, st, tension, true);
}

}  // namespace fem
