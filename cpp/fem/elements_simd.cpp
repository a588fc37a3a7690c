#include "fem/elements_simd.hpp"

#include "fem/elements_lanes.hpp"

namespace fem {

using lanes::Lane;
using lanes::Mask;
using lanes::Mat3L;
using lanes::rotation_of;
using lanes::transpose_times;

int corotational_block(const Model& m, const Points& x, Eigen::Quaterniond* q, int first,
                       Points& f_int, double& energy) {
  // Gather F = Ds Dm^-1 for the four elements.
  Mat3L Ds, D;
  for (int l = 0; l < 4; ++l) {
    const int e = first + l;
    const int* v = m.tets.col(e).data();
    for (int j = 0; j < 3; ++j) {
      for (int c = 0; c < 3; ++c) Ds.a[c][j][l] = x(c, v[j + 1]) - x(c, v[0]);
    }
    const Mat3& Dm = m.Dm_inv[e];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) D.a[i][j][l] = Dm(i, j);
    }
  }
  Mat3L F;
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < 3; ++k) {
      F.a[c][k] = Ds.a[c][0] * D.a[0][k] + Ds.a[c][1] * D.a[1][k] + Ds.a[c][2] * D.a[2][k];
    }
  }
  const Lane det = F.a[0][0] * (F.a[1][1] * F.a[2][2] - F.a[1][2] * F.a[2][1]) -
                   F.a[0][1] * (F.a[1][0] * F.a[2][2] - F.a[1][2] * F.a[2][0]) +
                   F.a[0][2] * (F.a[1][0] * F.a[2][1] - F.a[1][1] * F.a[2][0]);
  Mask good = det > 0;

  // Two warm-started Newton steps of the polar decomposition (see polar_rotation).
  Lane qw, qx, qy, qz;
  for (int l = 0; l < 4; ++l) {
    qw[l] = q[l].w();
    qx[l] = q[l].x();
    qy[l] = q[l].y();
    qz[l] = q[l].z();
  }
  Lane w2;
  for (int it = 0; it < 2; ++it) {
    const Mat3L R = rotation_of(qw, qx, qy, qz);
    const Mat3L A = transpose_times(R, F);
    const Lane a0 = A.a[2][1] - A.a[1][2], a1 = A.a[0][2] - A.a[2][0], a2 = A.a[1][0] - A.a[0][1];
    const Lane tr = A.a[0][0] + A.a[1][1] + A.a[2][2];
    const Lane m00 = tr - A.a[0][0], m11 = tr - A.a[1][1], m22 = tr - A.a[2][2];
    const Lane m01 = -0.5 * (A.a[0][1] + A.a[1][0]), m02 = -0.5 * (A.a[0][2] + A.a[2][0]);
    const Lane m12 = -0.5 * (A.a[1][2] + A.a[2][1]);
    const Lane c00 = m11 * m22 - m12 * m12, c01 = m02 * m12 - m01 * m22;
    const Lane c02 = m01 * m12 - m02 * m11, c11 = m00 * m22 - m02 * m02;
    const Lane c12 = m01 * m02 - m00 * m12, c22 = m00 * m11 - m01 * m01;
    const Lane detM = m00 * c00 + m01 * c01 + m02 * c02;
    good = good && (m00 > 0) && (c22 > 0) && (detM > 0);
    const Lane inv = good.select(1.0 / detM, Lane::Zero());
    const Lane h0 = 0.5 * inv * (c00 * a0 + c01 * a1 + c02 * a2);
    const Lane h1 = 0.5 * inv * (c01 * a0 + c11 * a1 + c12 * a2);
    const Lane h2 = 0.5 * inv * (c02 * a0 + c12 * a1 + c22 * a2);
    // q <- q (1, h), normalised: a Cayley step by w = 2h.
    const Lane nw = qw - qx * h0 - qy * h1 - qz * h2;
    const Lane nx = qx + qw * h0 + qy * h2 - qz * h1;
    const Lane ny = qy + qw * h1 + qz * h0 - qx * h2;
    const Lane nz = qz + qw * h2 + qx * h1 - qy * h0;
    const Lane scale = (nw * nw + nx * nx + ny * ny + nz * nz).rsqrt();
    qw = nw * scale;
    qx = nx * scale;
    qy = ny * scale;
    qz = nz * scale;
    w2 = 4.0 * (h0 * h0 + h1 * h1 + h2 * h2);
  }
  good = good && (w2 < 1e-10);

  // Stress, energy and forces V P Dm^-T.
  const Mat3L R = rotation_of(qw, qx, qy, qz);
  const Lane tr = R.a[0][0] * F.a[0][0] + R.a[1][0] * F.a[1][0] + R.a[2][0] * F.a[2][0] +
                  R.a[0][1] * F.a[0][1] + R.a[1][1] * F.a[1][1] + R.a[2][1] * F.a[2][1] +
                  R.a[0][2] * F.a[0][2] + R.a[1][2] * F.a[1][2] + R.a[2][2] * F.a[2][2] - 3.0;
  Lane vol;
  for (int l = 0; l < 4; ++l) vol[l] = m.volume[first + l];
  Mat3L P;
  Lane dev = Lane::Zero();
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < 3; ++k) {
      const Lane d = F.a[c][k] - R.a[c][k];
      dev += d * d;
      P.a[c][k] = vol * (2.0 * m.mu * d + m.lambda * tr * R.a[c][k]);
    }
  }
  const Lane psi = vol * (m.mu * dev + 0.5 * m.lambda * tr * tr);
  Mat3L H;  // H = V P D^T: column j is the force on node j + 1
  for (int c = 0; c < 3; ++c) {
    for (int j = 0; j < 3; ++j)
      H.a[c][j] = P.a[c][0] * D.a[j][0] + P.a[c][1] * D.a[j][1] + P.a[c][2] * D.a[j][2];
  }
  int bad = 0;
  for (int l = 0; l < 4; ++l) {
    if (!good[l]) {
      bad |= 1 << l;
      continue;
    }
    const int* v = m.tets.col(first + l).data();
    for (int c = 0; c < 3; ++c) {
      const double h0 = H.a[c][0][l], h1 = H.a[c][1][l], h2 = H.a[c][2][l];
      f_int(c, v[1]) += h0;
      f_int(c, v[2]) += h1;
      f_int(c, v[3]) += h2;
      f_int(c, v[0]) -= h0 + h1 + h2;
    }
    q[l] = Eigen::Quaterniond(qw[l], qx[l], qy[l], qz[l]);
    energy += psi[l];
  }
  return bad;
}

}  // namespace fem
