#pragma once
// Proof that the SuiteSparse backend links: a CHOLMOD factorization through Eigen's
// CholmodSupport (the way every flytrap sparse solver uses it).
#if !defined(FLYTRAP_HAS_SUITESPARSE)
#error "link flytrap::suitesparse to use flytrap/backends/suitesparse headers"
#endif

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCore>

namespace flytrap::backends::suitesparse {

/// Solves the 1-D Poisson system of size n (tridiagonal 2, -1) with CHOLMOD and returns the
/// max-norm residual; ~1e-15 when CHOLMOD works.
inline double poisson_residual(int n) {
  Eigen::SparseMatrix<double> A(n, n);
  for (int i = 0; i < n; ++i) {
    A.insert(i, i) = 2.0;
    if (i > 0) A.insert(i, i - 1) = -1.0;
    if (i + 1 < n) A.insert(i, i + 1) = -1.0;
  }
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(n);
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> llt(A);
  if (llt.info() != Eigen::Success) return -1.0;
  const Eigen::VectorXd x = llt.solve(b);
  return (A * x - b).cwiseAbs().maxCoeff();
}

}  // namespace flytrap::backends::suitesparse
