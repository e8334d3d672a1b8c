#include "voom/objects/hungarian.h"

#include <limits>

namespace voom {

namespace {

// Rows <= cols. Row potentials u, column potentials v keep reduced costs
// c(i, j) - u(i) - v(j) >= 0, tight on assigned pairs. Rows are added one at a time;
// each addition grows a Dijkstra-like alternating tree over the columns until it reaches
// a free column, then flips the path. Index 0 is a virtual column/row sentinel.
std::vector<int> SolveWide(const Eigen::MatrixXd& cost) {
  const int n = int(cost.rows()), m = int(cost.cols());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> row_of_col(m + 1, 0);  // 1-based row assigned to column j, 0 = free
  std::vector<int> previous_col(m + 1, 0);
  for (int row = 1; row <= n; ++row) {
    row_of_col[0] = row;
    int col0 = 0;
    std::vector<double> min_reduced(m + 1, inf);
    std::vector<bool> in_tree(m + 1, false);
    do {
      in_tree[col0] = true;
      const int i0 = row_of_col[col0];
      double delta = inf;
      int col1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (in_tree[j]) continue;
        const double reduced = cost(i0 - 1, j - 1) - u[i0] - v[j];
        if (reduced < min_reduced[j]) {
          min_reduced[j] = reduced;
          previous_col[j] = col0;
        }
        if (min_reduced[j] < delta) {
          delta = min_reduced[j];
          col1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (in_tree[j]) {
          u[row_of_col[j]] += delta;
          v[j] -= delta;
        } else {
          min_reduced[j] -= delta;
        }
      }
      col0 = col1;
    } while (row_of_col[col0] != 0);
    // Flip the augmenting path back to the root.
    do {
      const int col1 = previous_col[col0];
      row_of_col[col0] = row_of_col[col1];
      col0 = col1;
    } while (col0 != 0);
  }
  std::vector<int> assignment(n, -1);
  for (int j = 1; j <= m; ++j) {
    if (row_of_col[j] != 0) assignment[row_of_col[j] - 1] = j - 1;
  }
  return assignment;
}

}  // namespace

std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost) {
  if (cost.rows() == 0) return {};
  if (cost.cols() == 0) return std::vector<int>(cost.rows(), -1);
  if (cost.rows() <= cost.cols()) return SolveWide(cost);
  const std::vector<int> by_col = SolveWide(cost.transpose());
  std::vector<int> assignment(cost.rows(), -1);
  for (int j = 0; j < int(by_col.size()); ++j) {
    if (by_col[j] >= 0) assignment[by_col[j]] = j;
  }
  return assignment;
}

std::vector<int> MaxScoreMatching(const Eigen::MatrixXd& score,
                                  const Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>& valid) {
  // Cost -score on valid pairs, 0 on invalid ones (as good as leaving both unmatched):
  // any partial matching extends to a full assignment of the smaller side with the same
  // or lower cost, so the optimal assignment minus its invalid pairs is a maximum-score
  // matching. Scores are assumed >= 0.
  Eigen::MatrixXd cost = Eigen::MatrixXd::Zero(score.rows(), score.cols());
  for (int i = 0; i < score.rows(); ++i) {
    for (int j = 0; j < score.cols(); ++j) {
      if (valid(i, j)) cost(i, j) = -score(i, j);
    }
  }
  std::vector<int> assignment = SolveAssignment(cost);
  for (int i = 0; i < int(assignment.size()); ++i) {
    if (assignment[i] >= 0 && !valid(i, assignment[i])) assignment[i] = -1;
  }
  return assignment;
}

}  // namespace voom
