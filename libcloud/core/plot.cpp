#include "libcloud/core/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"

namespace cloud {

int Table::column(const std::string& name) const {
    auto it = std::find(columns.begin(), columns.end(), name);
    return it == columns.end() ? -1 : int(it - columns.begin());
}

Table readCsv(const std::string& path) {
    std::ifstream is(path);
    if (!is) CLOUD_THROW(IoError, qpath(path) << ": cannot open for reading");
    Table t;
    std::string line;
    if (!std::getline(is, line)) CLOUD_THROW(ValueError, qpath(path) << ": empty file, expected a CSV header");
    std::stringstream hs(line);
    for (std::string c; std::getline(hs, c, ',');) t.columns.push_back(c);
    int lineNo = 1;
    while (std::getline(is, line)) {
        ++lineNo;
        if (line.empty()) continue;
        std::vector<double> row;
        std::stringstream ls(line);
        for (std::string c; std::getline(ls, c, ',');) {
            if (!c.empty() && c[0] == '"') {  // a quoted text cell (no commas inside): not a number
                row.push_back(std::nan(""));
                continue;
            }
            char* end = nullptr;
            double v = std::strtod(c.c_str(), &end);
            if (end == c.c_str())
                CLOUD_THROW(ValueError, qpath(path) << ":" << lineNo << ": '" << c << "' is not a number");
            row.push_back(v);
        }
        if (row.size() != t.columns.size())
            CLOUD_THROW(ValueError,
                        qpath(path) << ":" << lineNo << ": " << row.size() << " values, expected " << t.columns.size());
        t.rows.push_back(row);
    }
    return t;
}

void plotSvgSeries(const std::vector<Table>& tables, const std::vector<std::string>& labels, const std::string& x,
                   const std::vector<std::string>& ys, const std::string& title, const std::string& path) {
    if (tables.empty()) CLOUD_THROW(ValueError, "plot: no table to plot");
    if (!labels.empty() && labels.size() != tables.size())
        CLOUD_THROW(ValueError, "plot: " << labels.size() << " labels for " << tables.size() << " inputs");
    auto col = [&](const Table& t, const std::string& n) {
        int c = t.column(n);
        if (c < 0) {
            std::string known;
            for (auto& k : t.columns) known += (known.empty() ? "" : ", ") + k;
            CLOUD_THROW(ValueError, "no column '" << n << "' (columns: " << known << ")");
        }
        return c;
    };
    static const char* kColours[] = {"#c03020", "#2060c0", "#20a040", "#c08000", "#8030a0", "#008080", "#606060"};
    const int W = 720, ph = 180, left = 80, right = 20, gap = 40;
    const int legendRows = labels.empty() ? 0 : int((labels.size() + 3) / 4);
    const int top = 40 + 18 * legendRows;
    const int H = top + int(ys.size()) * (ph + gap);
    std::ostringstream os;
    os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
       << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    os << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << title << "</text>\n";
    for (std::size_t s = 0; s < labels.size(); ++s) {
        const int lx = left + int(s % 4) * 160, ly = 40 + 18 * int(s / 4);
        os << "<line x1=\"" << lx << "\" y1=\"" << ly - 4 << "\" x2=\"" << lx + 24 << "\" y2=\"" << ly - 4
           << "\" stroke=\"" << kColours[s % 7] << "\" stroke-width=\"2\"/>\n";
        os << "<text x=\"" << lx + 30 << "\" y=\"" << ly << "\">" << labels[s] << "</text>\n";
    }
    double x0 = 1e300, x1 = -1e300;
    for (const Table& t : tables) {
        const int cx = col(t, x);
        for (auto& r : t.rows) x0 = std::min(x0, r[cx]), x1 = std::max(x1, r[cx]);
    }
    if (!(x1 > x0)) x1 = x0 + 1;
    for (std::size_t k = 0; k < ys.size(); ++k) {
        const int py = top + int(k) * (ph + gap);
        double y0 = 1e300, y1 = -1e300;
        for (const Table& t : tables) {
            const int cy = col(t, ys[k]);
            for (auto& r : t.rows) y0 = std::min(y0, r[cy]), y1 = std::max(y1, r[cy]);
        }
        if (!(y1 > y0)) y1 = y0 + 1e-12 + std::abs(y0) * 0.1, y0 -= std::abs(y0) * 0.1;
        const double pad = (y1 - y0) * 0.05;
        y0 -= pad, y1 += pad;
        auto X = [&](double v) { return left + (v - x0) / (x1 - x0) * (W - left - right); };
        auto Y = [&](double v) { return py + ph - (v - y0) / (y1 - y0) * ph; };
        os << "<rect x=\"" << left << "\" y=\"" << py << "\" width=\"" << W - left - right << "\" height=\"" << ph
           << "\" fill=\"none\" stroke=\"#888\"/>\n";
        os << "<text x=\"" << left - 6 << "\" y=\"" << py + 10 << "\" text-anchor=\"end\">" << y1 << "</text>\n";
        os << "<text x=\"" << left - 6 << "\" y=\"" << py + ph << "\" text-anchor=\"end\">" << y0 << "</text>\n";
        os << "<text x=\"" << left + 6 << "\" y=\"" << py + 16 << "\">" << ys[k] << "</text>\n";
        for (std::size_t s = 0; s < tables.size(); ++s) {
            const Table& t = tables[s];
            const int cx = col(t, x), cy = col(t, ys[k]);
            os << "<polyline fill=\"none\" stroke=\"" << kColours[s % 7] << "\" stroke-width=\"1.5\" points=\"";
            for (auto& r : t.rows) os << X(r[cx]) << "," << Y(r[cy]) << " ";
            os << "\"/>\n";
        }
        os << "<text x=\"" << W - right << "\" y=\"" << py + ph + 16 << "\" text-anchor=\"end\">" << x << " " << x1
           << "</text>\n";
    }
    os << "</svg>\n";
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream f(tmp);
        f << os.str();
        if (!f.flush()) CLOUD_THROW(IoError, qpath(path) << ": write failed");
    });
}

}  // namespace cloud
