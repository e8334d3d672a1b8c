#pragma once
// Optimal one-to-one assignment (Hungarian algorithm, Kuhn-Munkres with potentials and
// shortest augmenting paths: O(n^2 m) for n <= m, rectangular matrices allowed).
#include <vector>

#include <Eigen/Core>

namespace voom {

// Minimises the total cost of assigning every row to a distinct column when rows <= cols
// (every column to a distinct row otherwise). Returns, per row, its column or -1 (only
// when rows > cols). Costs must be finite.
std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost);

// Maximum-total-score partial matching: only pairs with valid(i, j) may be matched, and an
// unmatched row costs nothing. Returns, per row, its column or -1.
std::vector<int> MaxScoreMatching(const Eigen::MatrixXd& score, const Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>& valid);

}  // namespace voom
