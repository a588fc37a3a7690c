// Four elements at a time: one AVX register (Eigen::Array4d) per scalar of a 3 x 3 matrix,
// for the SIMD tangent (elements_tangent.cpp) and the force loop (elements_simd.cpp). The
// force loop shares only Mat3L, transpose_times and rotation_of: built on the gather helpers
// below too (gather_dm_inv, deformation_gradient) it ran 1.4-2x slower (measured).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fem/model.hpp"

namespace fem::lanes {

using Lane = Eigen::Array4d;  // one value for each of four elements
using Mask = Eigen::Array<bool, 4, 1>;

struct Mat3L {
  Lane a[3][3];
};

// C = A^T B.
inline Mat3L transpose_times(const Mat3L& A, const Mat3L& B) {
  Mat3L C;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k)
      C.a[i][k] = A.a[0][i] * B.a[0][k] + A.a[1][i] * B.a[1][k] + A.a[2][i] * B.a[2][k];
  }
  return C;
}

// The rotation of the unit quaternion (w, x, y, z).
inline Mat3L rotation_of(const Lane& w, const Lane& x, const Lane& y, const Lane& z) {
  Mat3L R;
  R.a[0][0] = 1 - 2 * (y * y + z * z);
  R.a[0][1] = 2 * (x * y - z * w);
  R.a[0][2] = 2 * (x * z + y * w);
  R.a[1][0] = 2 * (x * y + z * w);
  R.a[1][1] = 1 - 2 * (x * x + z * z);
  R.a[1][2] = 2 * (y * z - x * w);
  R.a[2][0] = 2 * (x * z - y * w);
  R.a[2][1] = 2 * (y * z + x * w);
  R.a[2][2] = 1 - 2 * (x * x + y * y);
  return R;
}

// The consistent twist coefficients D = c (tr(S) I - S)^-1, c = lambda tr(S - I) - 2 mu, with
// S = sym(R^T F) (corotational_twist's Consistent kind), the inverse by the adjugate; shared by
// the full model's SIMD tangent and the reduced model's element passes.
inline void consistent_twist(double lambda, double mu, const Mat3L& F, const Mat3L& R,
                             Lane D[3][3]) {
  const Mat3L A = transpose_times(R, F);
  const Lane s00 = A.a[0][0], s11 = A.a[1][1], s22 = A.a[2][2];
  const Lane s01 = 0.5 * (A.a[0][1] + A.a[1][0]), s02 = 0.5 * (A.a[0][2] + A.a[2][0]);
  const Lane s12 = 0.5 * (A.a[1][2] + A.a[2][1]);
  const Lane tr = s00 + s11 + s22;
  const Lane m00 = tr - s00, m11 = tr - s11, m22 = tr - s22;
  const Lane m01 = -s01, m02 = -s02, m12 = -s12;
  const Lane c00 = m11 * m22 - m12 * m12, c01 = m02 * m12 - m01 * m22;
  const Lane c02 = m01 * m12 - m02 * m11, c11 = m00 * m22 - m02 * m02;
  const Lane c12 = m01 * m02 - m00 * m12, c22 = m00 * m11 - m01 * m01;
  const Lane det = m00 * c00 + m01 * c01 + m02 * c02;
  const Lane c = (lambda * (tr - 3.0) - 2.0 * mu) / det;
  D[0][0] = c * c00;
  D[1][1] = c * c11;
  D[2][2] = c * c22;
  D[0][1] = D[1][0] = c * c01;
  D[0][2] = D[2][0] = c * c02;
  D[1][2] = D[2][1] = c * c12;
}

// The inverse edge matrices Dm^-1 of elements first..first+3.
inline Mat3L gather_dm_inv(const Model& m, int first) {
  Mat3L D;
  for (int l = 0; l < 4; ++l) {
    const Mat3& Dm = m.Dm_inv[first + l];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) D.a[i][j][l] = Dm(i, j);
    }
  }
  return D;
}

// F = Ds Dm^-1 of elements first..first+3 at positions x, with D = gather_dm_inv(m, first).
inline Mat3L deformation_gradient(const Model& m, const Points& x, int first, const Mat3L& D) {
  Mat3L Ds;
  for (int l = 0; l < 4; ++l) {
    const int* v = m.tets.col(first + l).data();
    for (int j = 0; j < 3; ++j) {
      for (int c = 0; c < 3; ++c) Ds.a[c][j][l] = x(c, v[j + 1]) - x(c, v[0]);
    }
  }
  Mat3L F;
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < 3; ++k) {
      F.a[c][k] = Ds.a[c][0] * D.a[0][k] + Ds.a[c][1] * D.a[1][k] + Ds.a[c][2] * D.a[2][k];
    }
  }
  return F;
}

}  // namespace fem::lanes
