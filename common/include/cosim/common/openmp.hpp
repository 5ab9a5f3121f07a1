#pragma once
// The OpenMP thread count, with or without OpenMP.

#ifdef _OPENMP
#include <omp.h>
#endif

namespace cosim {

/// The threads an OpenMP parallel region would use here (omp_get_max_threads()); 1 without OpenMP.
inline int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

}  // namespace cosim
