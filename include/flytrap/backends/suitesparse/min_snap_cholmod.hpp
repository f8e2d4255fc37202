#pragma once
#if !defined(FLYTRAP_HAS_SUITESPARSE)
#error "link flytrap::suitesparse to use this header"
#endif
// Minimum-derivative trajectories with a CHOLMOD sparse Cholesky (through Eigen's CholmodSupport).
//
// Same Hermite formulation as the banded solver (min_derivative.hpp), but the fixed vertex
// derivatives are eliminated rather than pinned: the unknowns are only the free derivatives,
// H_ff z_f = -H_fx z_x, with H assembled from the per-segment blocks Q_i as a sparse symmetric
// matrix. Any constraint pattern keeps H_ff sparse; CHOLMOD's fill-reducing ordering handles it.
// The symbolic analysis is reused while the constraint pattern and K stay the same.
// Allocates (assembly, CHOLMOD): for very large K or unusual patterns, not for hard real time.

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <cmath>
#include <vector>

#include "flytrap/trajectory/min_derivative.hpp"

namespace flytrap::traj::suitesparse {

template <int D>
class CholmodMinDerivativeSolver {
 public:
  using SpMat = Eigen::SparseMatrix<double>;

  Result setup(const MinDerivativeSettings& s) {
    if (Result r = s.validate(); !r) return r;
    settings_ = s;
    tables_.init(s.vertex_derivatives(), s.derivative);
    ready_ = true;
    pattern_K_ = -1;
    return Result::success();
  }

  MinDerivativeInfo solve(const MinDerivativeProblem<D>& pb, PiecewiseTrajectory<D>& out) {
    MinDerivativeInfo info;
    if (!detail::ready_and_valid(ready_, pb, settings_, info)) return info;
    const int K = pb.num_segments(), m = tables_.m, r = tables_.r;
    const int nvar = (K + 1) * m;
    // index map: free variables get 0..nf-1, fixed ones -1
    index_.assign(static_cast<std::size_t>(nvar), -1);
    std::vector<std::uint32_t> masks(static_cast<std::size_t>(K + 1));
    int nf = 0;
    for (int j = 0; j <= K; ++j) {
      masks[j] = pb.vertices[j].fixed;
      for (int q = 0; q < m; ++q)
        if (!pb.vertices[j].is_fixed(q)) index_[j * m + q] = nf++;
    }
    scale_.resize(static_cast<std::size_t>(K + 1));
    for (int j = 0; j <= K; ++j) {
      double s = 0.0;
      int c = 0;
      if (j > 0) { s += pb.durations[j - 1]; ++c; }
      if (j < K) { s += pb.durations[j]; ++c; }
      scale_[j] = s / c;
    }
    // scaled fixed values z = s^q x
    Eigen::MatrixXd zfix = Eigen::MatrixXd::Zero(nvar, D);
    for (int j = 0; j <= K; ++j) {
      double sq = 1.0;
      for (int q = 0; q < m; ++q, sq *= scale_[j])
        if (pb.vertices[j].is_fixed(q)) zfix.row(j * m + q) = sq * pb.vertices[j].value.col(q).transpose();
    }
    trip_.clear();
    trip_.reserve(static_cast<std::size_t>(K) * 4 * m * m);
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nf, D);
    for (int i = 0; i < K; ++i) {
      const double T = pb.durations[i];
      const double c = std::pow(T, 1 - 2 * r);
      for (int a = 0; a < 2 * m; ++a) {
        const int ja = a < m ? i : i + 1, qa = a < m ? a : a - m;
        const double fa = std::pow(T / scale_[ja], qa);
        const int ga = ja * m + qa;
        for (int b = 0; b < 2 * m; ++b) {
          const int jb = b < m ? i : i + 1, qb = b < m ? b : b - m;
          const int gb = jb * m + qb;
          const double v = c * fa * std::pow(T / scale_[jb], qb) * tables_.Qn(a, b);
          const int ia = index_[ga], ib = index_[gb];
          if (ia >= 0 && ib >= 0) {
            if (ia >= ib) trip_.emplace_back(ia, ib, v);  // lower triangle
          } else if (ia >= 0) {
            rhs.row(ia) -= v * zfix.row(gb);
          }
        }
      }
    }
    Eigen::MatrixXd z = zfix;
    if (nf > 0) {
      // Jacobi equilibration: unit diagonal, so the factor's pivots measure conditioning
      dinv_.setZero(nf);
      for (const auto& t : trip_)
        if (t.row() == t.col()) dinv_(t.row()) += t.value();
      for (int k = 0; k < nf; ++k) {
        if (!(dinv_(k) > 0.0)) {
          info.set(Result::error(Status::NumericalIssue, "CHOLMOD: free derivative %d does not enter the cost", k));
          return info;
        }
        dinv_(k) = 1.0 / std::sqrt(dinv_(k));
      }
      for (auto& t : trip_) t = Eigen::Triplet<double>(t.row(), t.col(), t.value() * dinv_(t.row()) * dinv_(t.col()));
      rhs = dinv_.asDiagonal() * rhs;
      H_.resize(nf, nf);
      H_.setFromTriplets(trip_.begin(), trip_.end());
      const bool same_pattern = (pattern_K_ == K && masks == masks_);
      if (!same_pattern) {
        llt_.analyzePattern(H_.selfadjointView<Eigen::Lower>());
        pattern_K_ = K;
        masks_ = masks;
      }
      llt_.factorize(H_.selfadjointView<Eigen::Lower>());
      if (llt_.info() != Eigen::Success) {
        pattern_K_ = -1;
        info.set(Result::error(Status::NumericalIssue, "CHOLMOD: cost has no unique minimum (fix more derivatives)"));
        return info;
      }
      if (const double rc = llt_.reciprocal_condition(); !(rc > 1e-13)) {
        pattern_K_ = -1;
        info.set(Result::error(Status::NumericalIssue,
                               "CHOLMOD: cost has no unique minimum (rcond %g): fix more derivatives", rc));
        return info;
      }
      const Eigen::MatrixXd zf = dinv_.asDiagonal() * llt_.solve(rhs);
      if (llt_.info() != Eigen::Success || !zf.allFinite()) {
        info.set(Result::error(Status::NumericalIssue, "CHOLMOD solve failed"));
        return info;
      }
      for (int g = 0; g < nvar; ++g)
        if (index_[g] >= 0) z.row(g) = zf.row(index_[g]);
    }
    // unscale and build segments
    Eigen::Matrix<double, Eigen::Dynamic, D, 0, kMaxVertexDerivatives, D> xs(m, D), xe(m, D);
    out.resize(static_cast<std::size_t>(K));
    auto state = [&](int j, auto& x) {
      double inv = 1.0;
      for (int q = 0; q < m; ++q, inv /= scale_[j])
        x.row(q) = pb.vertices[j].is_fixed(q) ? Eigen::Matrix<double, 1, D>(pb.vertices[j].value.col(q).transpose())
                                              : Eigen::Matrix<double, 1, D>(inv * z.row(j * m + q));
    };
    for (int i = 0; i < K; ++i) {
      state(i, xs);
      state(i + 1, xe);
      detail::hermite_to_segment<D>(tables_, pb.durations[i], xs, xe, out.segment(static_cast<std::size_t>(i)));
    }
    out.finalize();
    info.cost = trajectory_cost(out, r);
    if (!std::isfinite(info.cost)) {
      info.set(Result::error(Status::NumericalIssue, "non-finite cost"));
      return info;
    }
    info.status = Status::Ok;
    return info;
  }

 private:
  MinDerivativeSettings settings_{};
  HermiteTables tables_;
  std::vector<int> index_;
  std::vector<double> scale_;
  std::vector<Eigen::Triplet<double>> trip_;
  std::vector<std::uint32_t> masks_;
  SpMat H_;
  // CHOLMOD's supernodal LLT with access to cholmod_rcond (min/max pivot ratio squared)
  struct Llt : Eigen::CholmodSupernodalLLT<SpMat, Eigen::Lower> {
    double reciprocal_condition() { return cholmod_rcond(this->m_cholmodFactor, &this->cholmod()); }
  };
  Llt llt_;
  Eigen::VectorXd dinv_;
  int pattern_K_ = -1;
  bool ready_ = false;
};

}  // namespace flytrap::traj::suitesparse
