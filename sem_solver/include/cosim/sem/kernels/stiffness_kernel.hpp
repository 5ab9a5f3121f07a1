#pragma once
// Sum-factorisation kernel of the 2-D isotropic elastic stiffness, templated on the polynomial degree N.
// Internal to cosim::sem (used by elastic_operator.cpp); see ElasticOperator for the data layout.
//
// One batch = up to 4 elements, one per SIMD lane (GCC/Clang vector extension, 4 doubles: one AVX2
// register, or two SSE2 registers). For each batch:
//   gather   u_e(p) = u[ibool(e, p)]                                   (scalar loads, lane-interleaved)
//   grad     ∂u/∂ξ (i,j) = Σ_k D_ik u(k,j),  ∂u/∂η (i,j) = Σ_k D_jk u(i,k)  (sum factorisation, O(N³))
//   flux     F1 = αJw σ·∇ξ,  F2 = αJw σ·∇η  at each point (precombined coefficients)
//   div      f(i,j) = Σ_k D_ki F1(k,j) + Σ_k D_kj F2(i,k)
//   scatter  ku[ibool(e, p)] += f_e(p)   (lane after lane: elements of one batch may share points)
// Coefficients per point: axis-aligned batch [sx, sz] then (P, L, M) per point, with sx = ∂ξ/∂x,
// sz = ∂η/∂z, P = αJw(λ+2μ), L = αJwλ, M = αJwμ; general batch (ξx, ξz, ηx, ηz, P, L, M) per point.

#include <cstring>

#include "cosim/sem/elastic_operator.hpp"

namespace cosim::sem::kernels {

typedef double v4d __attribute__((vector_size(32)));
inline constexpr int kLanes = 4;
inline constexpr int kRectHeader = 2;  // lane vectors before the per-point coefficients (sx, sz)
inline constexpr int kRectPerPoint = 3;
inline constexpr int kGeneralPerPoint = 7;

inline v4d load4(const double* p) {
  v4d r;
  std::memcpy(&r, p, sizeof(r));  // unaligned vector load
  return r;
}

template <int N>
void stiffness_block(const ElasticOperator::Batch* batches, int n_batches, const double* coef,
                     const int* lane_ibool, const double* derivative, const double* u, double* ku) {
  constexpr int n = N + 1;
  constexpr int npe = n * n;
  double D[n][n];
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < n; ++k) D[i][k] = derivative[i * n + k];
  }
  v4d ux[npe], uz[npe], f1x[npe], f2x[npe], f1z[npe], f2z[npe];

  for (int b = 0; b < n_batches; ++b) {
    const ElasticOperator::Batch& batch = batches[b];
    const int* ib = lane_ibool + batch.ibool_offset;
    for (int p = 0; p < npe; ++p) {
      const int g0 = 2 * ib[kLanes * p + 0];
      const int g1 = 2 * ib[kLanes * p + 1];
      const int g2 = 2 * ib[kLanes * p + 2];
      const int g3 = 2 * ib[kLanes * p + 3];
      ux[p] = v4d{u[g0], u[g1], u[g2], u[g3]};
      uz[p] = v4d{u[g0 + 1], u[g1 + 1], u[g2 + 1], u[g3 + 1]};
    }
    const double* c = coef + batch.coef_offset;
    if (!batch.general) {
      const v4d sx = load4(c);
      const v4d sz = load4(c + kLanes);
      c += kRectHeader * kLanes;
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          v4d a1 = D[i][0] * ux[j * n];
          v4d b1 = D[i][0] * uz[j * n];
          v4d a2 = D[j][0] * ux[i];
          v4d b2 = D[j][0] * uz[i];
          for (int k = 1; k < n; ++k) {
            a1 += D[i][k] * ux[j * n + k];
            b1 += D[i][k] * uz[j * n + k];
            a2 += D[j][k] * ux[k * n + i];
            b2 += D[j][k] * uz[k * n + i];
          }
          const int p = j * n + i;
          const double* cp = c + kRectPerPoint * kLanes * p;
          const v4d P = load4(cp);
          const v4d L = load4(cp + kLanes);
          const v4d M = load4(cp + 2 * kLanes);
          const v4d exx = sx * a1;
          const v4d ezz = sz * b2;
          const v4d sxz = M * (sz * a2 + sx * b1);
          f1x[p] = sx * (P * exx + L * ezz);
          f2z[p] = sz * (L * exx + P * ezz);
          f2x[p] = sz * sxz;
          f1z[p] = sx * sxz;
        }
      }
    } else {
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          v4d a1 = D[i][0] * ux[j * n];
          v4d b1 = D[i][0] * uz[j * n];
          v4d a2 = D[j][0] * ux[i];
          v4d b2 = D[j][0] * uz[i];
          for (int k = 1; k < n; ++k) {
            a1 += D[i][k] * ux[j * n + k];
            b1 += D[i][k] * uz[j * n + k];
            a2 += D[j][k] * ux[k * n + i];
            b2 += D[j][k] * uz[k * n + i];
          }
          const int p = j * n + i;
          const double* cp = c + kGeneralPerPoint * kLanes * p;
          const v4d xix = load4(cp);
          const v4d xiz = load4(cp + kLanes);
          const v4d etax = load4(cp + 2 * kLanes);
          const v4d etaz = load4(cp + 3 * kLanes);
          const v4d P = load4(cp + 4 * kLanes);
          const v4d L = load4(cp + 5 * kLanes);
          const v4d M = load4(cp + 6 * kLanes);
          const v4d dux_dx = xix * a1 + etax * a2;
          const v4d dux_dz = xiz * a1 + etaz * a2;
          const v4d duz_dx = xix * b1 + etax * b2;
          const v4d duz_dz = xiz * b1 + etaz * b2;
          const v4d sxx = P * dux_dx + L * duz_dz;
          const v4d szz = L * dux_dx + P * duz_dz;
          const v4d sxz = M * (dux_dz + duz_dx);
          f1x[p] = xix * sxx + xiz * sxz;
          f2x[p] = etax * sxx + etaz * sxz;
          f1z[p] = xix * sxz + xiz * szz;
          f2z[p] = etax * sxz + etaz * szz;
        }
      }
    }
    const int lanes = batch.n_lanes;
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        v4d fx = D[0][i] * f1x[j * n] + D[0][j] * f2x[i];
        v4d fz = D[0][i] * f1z[j * n] + D[0][j] * f2z[i];
        for (int k = 1; k < n; ++k) {
          fx += D[k][i] * f1x[j * n + k] + D[k][j] * f2x[k * n + i];
          fz += D[k][i] * f1z[j * n + k] + D[k][j] * f2z[k * n + i];
        }
        const int p = j * n + i;
        const int* ip = ib + kLanes * p;
        if (lanes == kLanes) {
          for (int l = 0; l < kLanes; ++l) {
            const int g = 2 * ip[l];
            ku[g] += fx[l];
            ku[g + 1] += fz[l];
          }
        } else {
          for (int l = 0; l < lanes; ++l) {
            const int g = 2 * ip[l];
            ku[g] += fx[l];
            ku[g + 1] += fz[l];
          }
        }
      }
    }
  }
}

}  // namespace cosim::sem::kernels
