#include "fem/reduced_passes.hpp"

#include <algorithm>

#include "fem/corotational.hpp"
#include "fem/elements_lanes.hpp"
#include "fem/rotation.hpp"

namespace fem::reduced_passes {
namespace {

using Vec9 = Eigen::Matrix<double, 9, 1>;
using lanes::Lane;
using lanes::Mask;
using lanes::Mat3L;

const double* element_base(const ReducedModel& m, int e) {
  return m.element_maps.data() + static_cast<Eigen::Index>(e) * 9 * m.padded_modes;
}

// vec F - vec I = A_e q of sampled element e for the padded q.
Vec9 element_strain(const ReducedModel& m, int e, const VecX& qp) {
  const int P = m.padded_modes;
  const double* A = element_base(m, e);
  Vec4 acc[9];
  for (int k = 0; k < 9; ++k) acc[k].setZero();
  for (int i = 0; i < P; i += 4) {
    const Vec4 qb = qp.segment<4>(i);
    for (int k = 0; k < 9; ++k) acc[k] += Eigen::Map<const Vec4>(A + k * P + i).cwiseProduct(qb);
  }
  Vec9 f;
  for (int k = 0; k < 9; ++k) f[k] = acc[k].sum();
  return f;
}

// f(i:i+4) += A_e^T(i:i+4, :) v over the padded modes.
void add_element_force(const ReducedModel& m, int e, const Vec9& v, VecX& f) {
  const int P = m.padded_modes;
  const double* A = element_base(m, e);
  for (int i = 0; i < P; i += 4) {
    // Three independent sums: one chain of nine FMAs per block was latency-bound.
    Vec4 acc[3] = {f.segment<4>(i), Vec4::Zero(), Vec4::Zero()};
    for (int k = 0; k < 9; ++k) acc[k % 3] += Eigen::Map<const Vec4>(A + k * P + i) * v[k];
    f.segment<4>(i) = acc[0] + acc[1] + acc[2];
  }
}

// Rows i..i+4B of Z = A_e^T g (padded_modes x 4, column-major with leading dimension P) and of
// W = Z c for c = diag(c00, C) (C 3 x 3 symmetric). g = (vec R, vec R[e_k]x) has 27 non-zeros:
// R[e_0]x = (0, R_2, -R_1), R[e_1]x = (-R_2, 0, R_0), R[e_2]x = (R_1, -R_0, 0) by columns R_j.
// B blocks of 4 modes share each broadcast of R.
template <int B>
void element_z_rows(const double* A, int P, int i, const double* R, double c00, const Mat3& C,
                    double* Z, double* W) {
  Vec4 z[B][4];
  for (int b = 0; b < B; ++b) {
    for (int c = 0; c < 4; ++c) z[b][c].setZero();
  }
  for (int row = 0; row < 3; ++row) {
    Vec4 a0[B], a1[B], a2[B];  // rows of A_e for the entries (row, column 0 / 1 / 2) of dF
    for (int b = 0; b < B; ++b) {
      a0[b] = Eigen::Map<const Vec4>(A + row * P + i + 4 * b);
      a1[b] = Eigen::Map<const Vec4>(A + (3 + row) * P + i + 4 * b);
      a2[b] = Eigen::Map<const Vec4>(A + (6 + row) * P + i + 4 * b);
    }
    const double r0 = R[row], r1 = R[3 + row], r2 = R[6 + row];  // R(row, 0..2)
    for (int b = 0; b < B; ++b) {
      z[b][0] += a0[b] * r0 + a1[b] * r1 + a2[b] * r2;
      z[b][1] += a1[b] * r2 - a2[b] * r1;
      z[b][2] += a2[b] * r0 - a0[b] * r2;
      z[b][3] += a0[b] * r1 - a1[b] * r0;
    }
  }
  for (int b = 0; b < B; ++b) {
    const int row = i + 4 * b;
    for (int c = 0; c < 4; ++c) Eigen::Map<Vec4>(Z + c * P + row) = z[b][c];
    Eigen::Map<Vec4>(W + row) = c00 * z[b][0];
    for (int c = 0; c < 3; ++c) {
      Eigen::Map<Vec4>(W + (c + 1) * P + row) =
          z[b][1] * C(0, c) + z[b][2] * C(1, c) + z[b][3] * C(2, c);
    }
  }
}

// polar_rotation for four elements at once (det F > 0 in every lane): the same warm-started
// Newton steps with Cayley updates of the unit quaternions (qw, qx, qy, qz) and the same
// convergence test, per lane (a converged lane is left as it is). Returns the lanes where the
// iteration gave up (M not positive definite, or no convergence in 8 steps): polar_rotation
// takes those from their original warm start, with its Higham fallback.
Mask polar_lanes(const Mat3L& F, Lane& qw, Lane& qx, Lane& qy, Lane& qz, Mat3L& R) {
  R = lanes::rotation_of(qw, qx, qy, qz);
  Mask active = Mask::Constant(true), gave_up = Mask::Constant(false);
  for (int it = 0; it < 8; ++it) {
    const Mat3L A = lanes::transpose_times(R, F);
    const Lane a0 = A.a[2][1] - A.a[1][2], a1 = A.a[0][2] - A.a[2][0], a2 = A.a[1][0] - A.a[0][1];
    const Lane tr = A.a[0][0] + A.a[1][1] + A.a[2][2];
    const Lane m00 = tr - A.a[0][0], m11 = tr - A.a[1][1], m22 = tr - A.a[2][2];
    const Lane m01 = -0.5 * (A.a[0][1] + A.a[1][0]), m02 = -0.5 * (A.a[0][2] + A.a[2][0]);
    const Lane m12 = -0.5 * (A.a[1][2] + A.a[2][1]);
    const Lane c00 = m11 * m22 - m12 * m12, c01 = m02 * m12 - m01 * m22;
    const Lane c02 = m01 * m12 - m02 * m11, c11 = m00 * m22 - m02 * m02;
    const Lane c12 = m01 * m02 - m00 * m12, c22 = m00 * m11 - m01 * m01;
    const Lane det = m00 * c00 + m01 * c01 + m02 * c02;
    const Mask good = (m00 > 0) && (c22 > 0) && (det > 0);
    gave_up = gave_up || (active && !good);
    active = active && good;
    if (!active.any()) return gave_up;
    const Lane inv = active.select(1.0 / det, Lane::Zero());
    const Lane w0 = inv * (c00 * a0 + c01 * a1 + c02 * a2);
    const Lane w1 = inv * (c01 * a0 + c11 * a1 + c12 * a2);
    const Lane w2 = inv * (c02 * a0 + c12 * a1 + c22 * a2);
    // q <- q (1, w/2), normalised.
    const Lane h0 = 0.5 * w0, h1 = 0.5 * w1, h2 = 0.5 * w2;
    const Lane nw = qw - qx * h0 - qy * h1 - qz * h2;
    const Lane nx = qx + qw * h0 + qy * h2 - qz * h1;
    const Lane ny = qy + qw * h1 + qz * h0 - qx * h2;
    const Lane nz = qz + qw * h2 + qx * h1 - qy * h0;
    const Lane s = (nw * nw + nx * nx + ny * ny + nz * nz).rsqrt();
    qw = active.select(nw * s, qw);
    qx = active.select(nx * s, qx);
    qy = active.select(ny * s, qy);
    qz = active.select(nz * s, qz);
    R = lanes::rotation_of(qw, qx, qy, qz);
    active = active && !((w0 * w0 + w1 * w1 + w2 * w2) < 1e-10);
    if (!active.any()) return gave_up;
  }
  return gave_up || active;
}

// K(i:i+4B, j:j+4) += sum_k Z(i:i+4B, k) W(j:j+4, k) over the first `cols` columns of Z and W
// (column-major, leading dimension ld): the accumulators stay in registers over k.
template <int B>
void rank_tile(double* K, const double* Z, const double* W, Eigen::Index ld, int cols, int i,
               int j) {
  Vec4 acc[B][4];
  for (int b = 0; b < B; ++b) {
    for (int c = 0; c < 4; ++c) acc[b][c].setZero();
  }
  for (int k = 0; k < cols; ++k) {
    const double* zk = Z + k * ld + i;
    const double* wk = W + k * ld + j;
    for (int b = 0; b < B; ++b) {
      const Vec4 z = Eigen::Map<const Vec4>(zk + 4 * b);
      for (int c = 0; c < 4; ++c) acc[b][c] += z * wk[c];
    }
  }
  for (int b = 0; b < B; ++b) {
    for (int c = 0; c < 4; ++c) Eigen::Map<Vec4>(K + (j + c) * ld + i + 4 * b) += acc[b][c];
  }
}

// The lower 4 x 4-block triangle of K (P x P) += Z W^T over the first `cols` columns.
void rank_update(MatX& K, const MatX& Z, const MatX& W, int cols) {
  const int P = static_cast<int>(K.rows());
  for (int j = 0; j < P; j += 4) {
    int i = j;
    for (; i + 8 <= P; i += 8) rank_tile<2>(K.data(), Z.data(), W.data(), P, cols, i, j);
    if (i < P) rank_tile<1>(K.data(), Z.data(), W.data(), P, cols, i, j);
  }
}

}  // namespace

namespace {

// Forces of elements e0..e0+3 (those below n) added to st.fp, with vec F, vec R and the
// consistent twist D of each in st.element_FR. Returns the first inverted element, or -1.
int force_block(const ReducedModel& m, ReducedState& st, int e0) {
  const int count = std::min(4, m.n_elements - e0);
  Mat3L F;
  Lane qw = Lane::Ones(), qx = Lane::Zero(), qy = Lane::Zero(), qz = Lane::Zero();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) F.a[i][j] = Lane::Constant(i == j ? 1.0 : 0.0);
  }
  for (int l = 0; l < count; ++l) {
    Eigen::Map<Vec9> f(st.element_FR.col(e0 + l).data());
    f = element_strain(m, e0 + l, st.qp);
    f[0] += 1.0;
    f[4] += 1.0;
    f[8] += 1.0;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) F.a[i][j][l] = f[i + 3 * j];
    }
    const Eigen::Quaterniond& r = st.rotation[e0 + l];
    qw[l] = r.w();
    qx[l] = r.x();
    qy[l] = r.y();
    qz[l] = r.z();
  }
  const Lane det = F.a[0][0] * (F.a[1][1] * F.a[2][2] - F.a[1][2] * F.a[2][1]) -
                   F.a[0][1] * (F.a[1][0] * F.a[2][2] - F.a[1][2] * F.a[2][0]) +
                   F.a[0][2] * (F.a[1][0] * F.a[2][1] - F.a[1][1] * F.a[2][0]);
  for (int l = 0; l < count; ++l) {
    if (!(det[l] > 0)) return e0 + l;
  }
  Mat3L R;
  const Mask gave_up = polar_lanes(F, qw, qx, qy, qz, R);
  for (int l = 0; l < count; ++l) {
    Eigen::Quaterniond& rot = st.rotation[e0 + l];
    if (gave_up[l]) {
      Mat3 Fl, Rl;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) Fl(i, j) = F.a[i][j][l];
      }
      polar_rotation(Fl, rot, Rl);  // det F > 0 here
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) R.a[i][j][l] = Rl(i, j);
      }
    } else {
      rot = Eigen::Quaterniond(qw[l], qx[l], qy[l], qz[l]);
    }
  }
  Lane D[3][3];
  lanes::consistent_twist(m.lambda, m.mu, F, R, D);
  // P = 2 mu (F - R) + lambda tr(R^T F - I) R (corotational_stress), weighted.
  Lane tr = Lane::Constant(-3.0);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) tr += R.a[i][j] * F.a[i][j];
  }
  const Lane lt = m.lambda * tr;
  for (int l = 0; l < count; ++l) {
    const int e = e0 + l;
    double* fr = st.element_FR.col(e).data();
    const double w = m.element_weights[e];
    Vec9 wP;
    for (int j = 0; j < 3; ++j) {
      for (int i = 0; i < 3; ++i) {
        const double r = R.a[i][j][l];
        fr[9 + i + 3 * j] = r;
        fr[18 + i + 3 * j] = D[i][j][l];
        wP[i + 3 * j] = w * (2.0 * m.mu * (F.a[i][j][l] - r) + lt[l] * r);
      }
    }
    add_element_force(m, e, wP, st.fp);
  }
  return -1;
}

// Z_e^T and (c_e Z_e)^T of element e into columns 4 l .. 4 l + 3 of st.Zc and st.Wc.
void element_columns(const ReducedModel& m, ReducedState& st, int e, int l, TangentKind kind) {
  const int P = m.padded_modes;
  const double* fr = st.element_FR.col(e).data();
  Mat3 D;
  if (kind == TangentKind::Consistent) {
    D = Eigen::Map<const Mat3>(fr + 18);
  } else {
    bool projected = false;
    D = corotational_twist(Eigen::Map<const Mat3>(fr), Eigen::Map<const Mat3>(fr + 9), m.mu,
                           m.lambda, kind, projected);
  }
  const double wv = m.element_weights[e];
  const Mat3 C = wv * D;
  const double* A = element_base(m, e);
  double* Z = st.Zc.col(4 * l).data();
  double* W = st.Wc.col(4 * l).data();
  int i = 0;
  for (; i + 8 <= P; i += 8) element_z_rows<2>(A, P, i, fr + 9, m.lambda * wv, C, Z, W);
  if (i < P) element_z_rows<1>(A, P, i, fr + 9, m.lambda * wv, C, Z, W);
}

void start_forces(const ReducedModel& m, ReducedState& st, const VecX& q) {
  ++st.stats.force_evaluations;
  st.qp.setZero(m.padded_modes);
  st.qp.head(m.modes) = q;
  st.fp.setZero(m.padded_modes);
}

}  // namespace

int forces(const ReducedModel& m, ReducedState& st, const VecX& q) {
  start_forces(m, st, q);
  for (int e0 = 0; e0 < m.n_elements; e0 += 4) {
    const int bad = force_block(m, st, e0);
    if (bad >= 0) return bad;
  }
  st.f_int = st.fp.head(m.modes);
  return -1;
}

void tangent(const ReducedModel& m, ReducedState& st, TangentKind kind) {
  const int n = m.n_elements, chunk = static_cast<int>(st.Zc.cols()) / 4;
  ++st.stats.tangent_evaluations;
  st.Kp.setZero(m.padded_modes, m.padded_modes);
  for (int e0 = 0; e0 < n; e0 += chunk) {
    const int count = std::min(chunk, n - e0);
    for (int l = 0; l < count; ++l) element_columns(m, st, e0 + l, l, kind);
    rank_update(st.Kp, st.Zc, st.Wc, 4 * count);
  }
  st.K = m.K_const + st.Kp.topLeftCorner(m.modes, m.modes);
}

int forces_and_tangent(const ReducedModel& m, ReducedState& st, const VecX& q, TangentKind kind) {
  const int n = m.n_elements, chunk = static_cast<int>(st.Zc.cols()) / 4;
  start_forces(m, st, q);
  st.Kp.setZero(m.padded_modes, m.padded_modes);
  for (int e0 = 0; e0 < n; e0 += chunk) {
    const int count = std::min(chunk, n - e0);
    for (int b = 0; b < count; b += 4) {
      const int bad = force_block(m, st, e0 + b);
      if (bad >= 0) return bad;
    }
    for (int l = 0; l < count; ++l) element_columns(m, st, e0 + l, l, kind);
    rank_update(st.Kp, st.Zc, st.Wc, 4 * count);
  }
  ++st.stats.tangent_evaluations;
  st.f_int = st.fp.head(m.modes);
  st.K = m.K_const + st.Kp.topLeftCorner(m.modes, m.modes);
  return -1;
}

double element_det(const ReducedModel& m, const VecX& q, int e) {
  VecX qp = VecX::Zero(m.padded_modes);
  qp.head(m.modes) = q;
  const Vec9 f = element_strain(m, e, qp);
  return (Mat3::Identity() + Eigen::Map<const Mat3>(f.data())).determinant();
}

}  // namespace fem::reduced_passes
