#pragma once
// The read-out's kernels over standardised rows, made a panel of columns at a time (used by
// src/readout.cpp; declared here for its tests).
#include <Eigen/Dense>
#include <vector>

#include "hgg/readout.h"

namespace hgg::detail {

using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowsView = Eigen::Map<const RowMajorMatrix>;

// Columns per panel. A panel of a fold's rows is a few hundred kilobytes where the whole
// standardised copy was up to 13 MB a fold task (MSR-20 cross-subject): the copies were the
// fit's largest transient buffers, two threads' at once.
inline constexpr Eigen::Index kKernelPanel = 256;

struct FoldKernels {
  Eigen::MatrixXd in_in;     // rows `in` against themselves (in x in)
  Eigen::MatrixXd out_in;    // rows `out` against rows `in` (out x in)
  Eigen::RowVectorXd mean;   // per column, over rows `in`
  Eigen::RowVectorXd scale;  // per column: 1 / its standard deviation over rows `in` (1 for a
                             // constant column), times the column's weight
};

// requires: every index in `in` and `out` a row of x; `in` not empty; weights.size() ==
// x.cols(); panel >= 1.
// ensures: the kernels (linear: dot products; rbf: exp(-|a - b|^2 / columns)) between x's rows
// standardised by `mean` and `scale`, equal to the same computed on whole standardised copies
// to rounding (in_in exactly symmetric), for any panel width.
FoldKernels fold_kernels(const RowsView& x, const Eigen::RowVectorXd& weights,
                         const std::vector<Eigen::Index>& in, const std::vector<Eigen::Index>& out,
                         LinearKernel kernel, Eigen::Index panel = kKernelPanel);

// requires: mean, scale and coef as fold_kernels' and the dual's (in.size() rows).
// ensures: the standardised rows `in` transposed times coef (x.cols() x coef.cols()): a linear
// read-out's primal weights, a panel at a time.
Eigen::MatrixXd standardised_transpose_times(const RowsView& x, const std::vector<Eigen::Index>& in,
                                             const Eigen::RowVectorXd& mean,
                                             const Eigen::RowVectorXd& scale,
                                             const Eigen::MatrixXd& coef,
                                             Eigen::Index panel = kKernelPanel);

}  // namespace hgg::detail
