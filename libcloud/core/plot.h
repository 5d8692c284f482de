// libcloud/core/plot.h - line plots of per-frame metrics as SVG (no dependencies): the pictures
// the paper's Figs 15-16 are made of.
#pragma once

#include <string>
#include <vector>

namespace cloud {

struct Table {
    std::vector<std::string> columns;
    std::vector<std::vector<double>> rows;
    int column(const std::string& name) const;  ///< -1 if absent
};

/// Read a CSV with a header line (metrics.csv); quoted text cells read as NaN. @throw IoError / ValueError naming file
/// and line.
Table readCsv(const std::string& path);

/// One panel per column in `ys` against column `x`, the tables overlaid with one colour and
/// legend entry each (labels may be empty for a single table); written atomically.
/// @throw ValueError for an unknown column (listing the known ones) or a label count that
/// does not match.
void plotSvgSeries(const std::vector<Table>& tables, const std::vector<std::string>& labels, const std::string& x,
                   const std::vector<std::string>& ys, const std::string& title, const std::string& path);

}  // namespace cloud
