#include "fem/newton.hpp"

#include <chrono>
#include <cmath>
#include <limits>

#include "fem/cables.hpp"
#include "fem/compliance.hpp"
#include "fem/elements.hpp"
#include "fem/equilibrium.hpp"
#include "fem/errors.hpp"
#include "fem/lcp.hpp"

namespace fem {
namespace {

// Anderson depth for iterations on the stand-in of an indefinite tangent (linear convergence).
constexpr int kFallbackDepth = 6;
// Stagnation: the best merit has not halved in kStallWindow iterations (Newton's merit need
// not fall every iteration on a non-convex energy).
constexpr int kStallWindow = 12;
constexpr double kStallRatio = 0.5;
// A residual within this many units of round-off of the forces' size is converged.
constexpr double kRoundoffUnits = 1e3;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

double element_det(const Model& m, const Points& x, int e) {
  Mat3 Ds;
  for (int a = 1; a < 4; ++a) Ds.col(a - 1) = x.col(m.tets(a, e)) - x.col(m.tets(0, e));
  return (Ds * m.Dm_inv[e]).determinant();
}

namespace {

// ws.residual = f_int - load_scale * f_gravity - f_external - Ha^T lambda on the free DOFs.
void compute_residual(const Model& m, Workspace& ws) {
  gather_free(m, ws.f_int, ws.residual);
  ws.residual.noalias() -= ws.load_scale * ws.gravity_free;
  ws.residual.noalias() -= ws.external_free;
  ws.residual.noalias() -= ws.HaT * ws.lambda;
}

struct Measure {
  double residual;    // |r| / |f_ext|
  double constraint;  // worst cable complementarity violation / rest length
  double reference;   // |f_ext| (N)
};

Measure measure(const Model& m, Workspace& ws) {
  ws.rhs.noalias() = ws.HaT * ws.lambda;
  // A force scale for states without load: one element's stiffness times its size.
  const double floor = 1e-3 * m.mu * m.mean_edge_length * m.mean_edge_length;
  const double ref = std::max(
      ws.load_scale * ws.gravity_free.norm() + ws.external_free.norm() + ws.rhs.norm(), floor);
  double worst = 0.0;
  for (int c = 0; c < m.n_actuators(); ++c) {
    if (ws.mode[c] != CableMode::Displacement) continue;
    const double gap = ws.delta[c] - ws.delta_cmd[c];
    const double v = ws.lambda[c] > 0 ? std::abs(gap) : std::max(0.0, -gap);
    worst = std::max(worst, v / m.cables[c].rest_length);
  }
  return {ws.residual.norm() / ref, worst, ref};
}

// The merit that round-off alone leaves: the residual sums element forces of the size of
// |f_int| (larger than the load where stresses balance each other), each exact to eps.
double roundoff_floor(const Model& m, const Workspace& ws, const Measure& now) {
  const double forces = std::max(ws.f_int.norm(), now.reference);
  return kRoundoffUnits * std::numeric_limits<double>::epsilon() * std::sqrt(double(m.n_free)) *
         forces / now.reference;
}

// One (modified) Newton update: the step ws.dx and the tension step `dlambda`.
void newton_step(const Model& m, Workspace& ws, const Measure& now, SmallVec& dlambda) {
  const int na = m.n_actuators();
  auto t0 = Clock::now();
  update_actuator_solves(m, ws);
  // Modified Newton only needs an approximate inverse: the residual is exact anyway.
  const bool single = ws.settings.mixed_precision && !ws.double_solves && ws.factor->has_single() &&
                      ws.settings.factor_policy != FactorPolicy::EveryIteration;
  if (now.residual <= 0.1 * ws.settings.rtol) {
    // Forces already balanced (a new cable command from an equilibrium): only the cables move.
    ws.y0.setZero();
  } else {
    ws.rhs = -ws.residual;
    if (single) {
      ws.factor->forward_single(ws.rhs, ws.y0);
    } else {
      ws.factor->forward(ws.rhs, ws.y0);
    }
  }
  // Linearised displacements: delta + Ha dx = delta + q + W dlambda.
  const SmallMat W = ws.Ya.transpose() * ws.Ya;
  const SmallVec q = ws.Ya.transpose() * ws.y0;
  dlambda.setZero(na);
  int disp[kMaxCables];
  int k = 0;
  for (int c = 0; c < na; ++c) {
    if (ws.mode[c] == CableMode::Force) {
      dlambda[c] = ws.lambda_cmd[c] - ws.lambda[c];
    } else {
      disp[k++] = c;
    }
  }
  if (k > 0) {
    // In terms of the new tensions l of the displacement cables: w = Wd l + b >= 0.
    SmallMat Wd(k, k);
    SmallVec b(k), l(k);
    ws.lcp_active.resize(k);
    for (int i = 0; i < k; ++i) {
      const int ci = disp[i];
      b[i] = ws.delta[ci] + q[ci] - ws.delta_cmd[ci] - W.row(ci).dot(ws.lambda);
      for (int c = 0; c < na; ++c) {
        if (ws.mode[c] == CableMode::Force) b[i] += W(ci, c) * ws.lambda_cmd[c];
      }
      for (int j = 0; j < k; ++j) Wd(i, j) = W(ci, disp[j]);
      ws.lcp_active[i] = ws.lambda[ci] > 0;
    }
    if (solve_lcp(Wd, b, l, ws.lcp_active) < 0) {
      throw InfeasibleCommandError(
          concat("the cable commands have no equilibrium: the compliance matrix of the taut "
                 "cables is singular (do two cables act identically?), first cable ",
                 disp[0], " '", m.cables[disp[0]].name, "'"),
          disp[0]);
    }
    for (int i = 0; i < k; ++i) dlambda[disp[i]] = l[i] - ws.lambda[disp[i]];
  }
  ws.z = ws.y0;
  ws.z.noalias() += ws.Ya * dlambda;
  if (single) {
    ws.factor->backward_single(ws.z, ws.dx);
  } else {
    ws.factor->backward(ws.z, ws.dx);
  }
  ws.stats.t_solve += since(t0);
}

void apply_step(const Model& m, Workspace& ws, double alpha) {
  ws.x = ws.x_backup;
  add_free(m, alpha, ws.dx, ws.x);
  ws.state_evaluated = false;
}

// Background policy: start the worker on first use, and swap in the factor it finished.
void start_or_take_background_factor(const Model& m, Workspace& ws) {
  if (ws.background && ws.background->kind() != ws.settings.tangent) ws.background.reset();
  if (!ws.background) {
    if (!ws.factor->ok()) refactorize(m, ws);
    ws.background = std::make_unique<BackgroundFactorizer>(m, ws.settings.tangent, *ws.factor);
    return;
  }
  take_background_factor(ws, false);
}

// Mixes the modified-Newton step (ws.dx, dlambda) with the previous ones (Anderson). Tensions
// are scaled by a cable compliance so that both parts of the iterate are lengths.
void accelerate(const Model& m, Workspace& ws, SmallVec& dlambda) {
  const int nf = m.n_free, na = m.n_actuators();
  const int depth = ws.settings.anderson_depth > 0 ? ws.settings.anderson_depth : kFallbackDepth;
  if (ws.anderson_z.size() != nf + na || ws.anderson_depth_used != depth) {
    ws.anderson_depth_used = depth;
    ws.anderson.resize(nf + na, depth);
    ws.anderson_z.setZero(nf + na);
    ws.anderson_g.setZero(nf + na);
  }
  const double scale = na > 0 ? ws.Ya.squaredNorm() / na : 1.0;  // mean diag(Waa), m/N
  gather_free(m, ws.x, ws.anderson_z);                           // the first n_free entries
  ws.anderson_z.tail(na) = scale * ws.lambda;
  ws.anderson_g.head(nf) = ws.dx;
  ws.anderson_g.tail(na) = scale * dlambda;
  ws.anderson.mix(ws.anderson_z, ws.anderson_g);
  ws.dx = ws.anderson_g.head(nf);
  dlambda = ws.anderson_g.tail(na) / scale;
}

// Evaluates everything at ws.x; returns the first inverted element or -1.
int evaluate(const Model& m, Workspace& ws) {
  auto t0 = Clock::now();
  const int inverted = evaluate_elements(m, ws);
  ws.stats.t_elements += since(t0);
  if (inverted >= 0) return inverted;
  update_cables(m, ws);
  update_effectors(m, ws);
  compute_residual(m, ws);
  ws.state_evaluated = true;
  return -1;
}

// Newton iterations at fixed commands. Throws on failure; the state is then undefined.
void solve_fixed_commands(const Model& m, Workspace& ws) {
  const SolverSettings& s = ws.settings;
  // Positions unchanged since the last evaluation: only the loads may differ.
  const int inverted = ws.state_evaluated ? (compute_residual(m, ws), -1) : evaluate(m, ws);
  if (inverted >= 0) {
    throw InvertedElementError(inverted, element_det(m, ws.x, inverted), "in the start state");
  }
  SmallVec dlambda;
  double previous = std::numeric_limits<double>::infinity();
  double progress_mark = std::numeric_limits<double>::infinity();  // best merit, halved
  ws.stats.history.clear();
  ws.anderson.clear();
  ws.double_solves = false;
  int stall_start = 0;  // the iteration of the last halving of the best merit
  if (s.factor_policy == FactorPolicy::Background) start_or_take_background_factor(m, ws);
  for (int it = 0;; ++it) {
    const Measure now = measure(m, ws);
    ws.stats.residual = now.residual;
    ws.stats.constraint = now.constraint;
    const double merit = std::max(now.residual, now.constraint);
    if (ws.stats.history.size() < ws.stats.history.capacity()) ws.stats.history.push_back(merit);
    if (merit <= s.rtol || (s.single_linearization && it == 1)) {
      ws.stats.iterations = it;
      if (ws.background) ws.background->submit(ws.x, ws.rotation, ws.lambda);
      return;
    }
    // Stagnation: accept a residual at round-off; otherwise solve in double precision with a
    // fresh factor once, then give up early (the caller sub-steps the command).
    if (merit < kStallRatio * progress_mark) {
      progress_mark = merit;
      stall_start = it;
    }
    if (it - stall_start >= kStallWindow) {
      if (merit <= roundoff_floor(m, ws, now)) {
        ws.stats.iterations = it;
        ws.stats.roundoff_accepted = true;
        if (ws.background) ws.background->submit(ws.x, ws.rotation, ws.lambda);
        return;
      }
      const bool single_used = s.mixed_precision && s.factor_policy != FactorPolicy::EveryIteration;
      if (!single_used || ws.double_solves) {
        throw ConvergenceError(
            concat("no equilibrium: Newton's method stagnated after ", it,
                   " iterations at relative residual ", now.residual, ", cable constraint ",
                   now.constraint, " (tolerance ", s.rtol, ")"),
            it);
      }
      ws.double_solves = true;
      refactorize(m, ws);
      ws.anderson.clear();
      stall_start = it;
    }
    if (it == s.max_iterations) {
      throw ConvergenceError(
          concat("no equilibrium after ", it, " Newton iterations: relative residual ",
                 now.residual, ", cable constraint ", now.constraint, " (tolerance ", s.rtol, ")"),
          it);
    }
    bool refactor = !ws.factor->ok();
    switch (s.factor_policy) {
      case FactorPolicy::EveryIteration:
        refactor = true;
        break;
      case FactorPolicy::EveryStep:
        // Also when the start state's factor stops contracting (a large command step).
        refactor = refactor || it == 0 || (it > 1 && merit > s.reuse_contraction * previous);
        break;
      case FactorPolicy::Reuse:
        // The first update turns the command change into a force residual, so contraction
        // is judged from the second update on.
        refactor = refactor || (it > 1 && merit > s.reuse_contraction * previous) ||
                   (it == 0 && s.reuse_max_age > 0 && ws.factor_age >= s.reuse_max_age);
        break;
      case FactorPolicy::Background:
        // Fresh factors arrive from the worker; factorise here only if the iteration stalls.
        refactor = refactor || (it > 3 && merit > 0.9 * previous);
        break;
    }
    if (refactor && !(ws.factor_current && ws.factor->ok())) {
      refactorize(m, ws);
      // The fixed-point map changed, unless the tangent is the positive definite stand-in
      // of an indefinite one: its iterations converge linearly and are accelerated across
      // refactorisations.
      if (ws.stats.tangent_consistent) ws.anderson.clear();
    }
    previous = merit;
    newton_step(m, ws, now, dlambda);
    const bool modified = s.anderson_depth > 0 && s.factor_policy != FactorPolicy::EveryIteration;
    if (modified || (!ws.stats.tangent_consistent && it > 0)) accelerate(m, ws, dlambda);
    ws.x_backup = ws.x;
    ws.lambda_backup = ws.lambda;
    double alpha = 1.0;
    int bad = -1;
    for (int halving = 0; halving <= 10; ++halving, alpha *= 0.5) {
      apply_step(m, ws, alpha);
      ws.lambda = (ws.lambda_backup + alpha * dlambda).cwiseMax(0.0);
      bad = evaluate(m, ws);
      if (bad < 0) break;
    }
    if (bad >= 0) {
      throw InvertedElementError(
          bad, element_det(m, ws.x, bad),
          concat("at Newton iteration ", it + 1, " even after 10 step halvings"));
    }
    ws.factor_current = false;
  }
}

}  // namespace

int evaluate_state(const Model& m, Workspace& ws) { return evaluate(m, ws); }

void newton_iterations(const Model& m, Workspace& ws) { solve_fixed_commands(m, ws); }

}  // namespace fem
