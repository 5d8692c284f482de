#include "vdb/study.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"
#include "libcloud/core/plot.h"
#include "vdb/run_scene.h"

namespace cloud {

namespace fs = std::filesystem;

Variation parseVariation(const std::string& arg) {
    const auto eq = arg.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 >= arg.size())
        CLOUD_THROW(ValueError, "--vary '" << arg << "': expected key=v1,v2,...");
    Variation v;
    v.first = arg.substr(0, eq);
    ParamSet probe;  // validates the key and every value against the table
    std::stringstream ss(arg.substr(eq + 1));
    for (std::string x; std::getline(ss, x, ',');) {
        probe.set(v.first, x, "--vary");
        v.second.push_back(x);
    }
    return v;
}

std::vector<std::vector<std::string>> settingGrid(const std::vector<Variation>& vars) {
    std::vector<std::vector<std::string>> grid{{}};
    for (const auto& v : vars) {
        std::vector<std::vector<std::string>> next;
        for (const auto& g : grid)
            for (const auto& x : v.second) {
                auto h = g;
                h.push_back(v.first + "=" + x);
                next.push_back(h);
            }
        grid.swap(next);
    }
    return grid;
}

namespace {
std::string join(const std::vector<std::string>& s) {
    std::string r;
    for (const auto& x : s) r += (r.empty() ? "" : " ") + x;
    return r;
}
std::string runName(std::size_t k) {
    char b[32];
    std::snprintf(b, sizeof b, "run_%03zu", k);
    return b;
}
}  // namespace

StudyRow summariseRun(const std::string& runDir, const std::string& setting) {
    Table t = readCsv((fs::path(runDir) / "metrics.csv").string());
    if (t.rows.empty()) CLOUD_THROW(ValueError, qpath(runDir) << ": metrics.csv has no frame");
    auto c = [&](const char* n) {
        int i = t.column(n);
        if (i < 0) CLOUD_THROW(ValueError, qpath(runDir) << ": metrics.csv has no column " << n);
        return i;
    };
    StudyRow r;
    r.setting = setting;
    const auto& last = t.rows.back();
    r.particles = last[c("count")];
    r.finalIou = last[c("iou")];
    r.coverage = last[c("coverage")];
    r.leakage = last[c("leakage")];
    r.densityError = last[c("density_error")];
    r.finalMomentum = last[c("mean_momentum")];
    double ms = 0;
    for (std::size_t k = 1; k < t.rows.size(); ++k) ms += t.rows[k][c("ms_frame")];
    r.msFrame = t.rows.size() > 1 ? ms / double(t.rows.size() - 1) : 0;
    for (const auto& row : t.rows) {
        r.peakMomentum = std::max(r.peakMomentum, row[c("mean_momentum")]);
        if (r.framesToIou90 < 0 && row[c("iou")] >= 0.9) r.framesToIou90 = int(row[c("frame")]);
    }
    for (std::size_t i = 0; i < t.columns.size(); ++i)
        if (t.columns[i].rfind("ms_", 0) == 0 && t.columns[i] != "ms_frame") {
            double s = 0;
            for (std::size_t k = 1; k < t.rows.size(); ++k) s += t.rows[k][i];
            r.msStage.emplace_back(t.columns[i].substr(3), t.rows.size() > 1 ? s / double(t.rows.size() - 1) : 0);
        }
    return r;
}

void markPareto(std::vector<StudyRow>& rows) {
    for (auto& a : rows) {
        a.pareto = true;
        for (const auto& b : rows)
            if (&a != &b && b.msFrame <= a.msFrame && b.finalIou >= a.finalIou &&
                (b.msFrame < a.msFrame || b.finalIou > a.finalIou))
                a.pareto = false;
    }
}

void writeStudy(const std::vector<StudyRow>& rows, const std::string& dir) {
    std::vector<std::string> stages;
    for (const auto& r : rows)
        for (const auto& s : r.msStage)
            if (std::find(stages.begin(), stages.end(), s.first) == stages.end()) stages.push_back(s.first);
    std::sort(stages.begin(), stages.end());
    writeAtomically((fs::path(dir) / "study.csv").string(), [&](const std::string& tmp) {
        std::ofstream os(tmp);
        os << "setting,particles,ms_frame,final_iou,coverage,leakage,density_error,frames_to_iou_0.9,peak_momentum,"
              "final_momentum,pareto";
        for (const auto& s : stages) os << ",ms_" << s;
        os << "\n";
        for (const auto& r : rows) {
            os << "\"" << r.setting << "\"," << r.particles << "," << r.msFrame << "," << r.finalIou << ","
               << r.coverage << "," << r.leakage << "," << r.densityError << "," << r.framesToIou90 << ","
               << r.peakMomentum << "," << r.finalMomentum << "," << (r.pareto ? 1 : 0);
            for (const auto& s : stages) {
                double v = 0;
                for (const auto& q : r.msStage)
                    if (q.first == s) v = q.second;
                os << "," << v;
            }
            os << "\n";
        }
        if (!os.flush()) CLOUD_THROW(IoError, qpath(tmp) << ": write failed");
    });
    // Scatter: x = ms/frame, y = final IoU; the front in red, joined.
    double x0 = 1e300, x1 = -1e300, y0 = 0, y1 = 1;
    for (const auto& r : rows) x0 = std::min(x0, r.msFrame), x1 = std::max(x1, r.msFrame);
    if (!(x1 > x0)) x0 -= 1, x1 += 1;
    const int W = 720, H = 420, L = 70, R = 20, T = 40, B = 50;
    auto X = [&](double v) { return L + (v - x0) / (x1 - x0) * (W - L - R); };
    auto Y = [&](double v) { return T + (1 - (v - y0) / (y1 - y0)) * (H - T - B); };
    std::ostringstream os;
    os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
       << "\" font-family=\"sans-serif\" font-size=\"11\"><rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
       << "<text x=\"" << W / 2
       << "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">final IoU against ms per frame "
          "(red: Pareto front)</text>\n"
       << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
       << "\" fill=\"none\" stroke=\"#888\"/>\n"
       << "<text x=\"" << L << "\" y=\"" << H - 20 << "\">" << x0 << " ms</text><text x=\"" << W - R << "\" y=\""
       << H - 20 << "\" text-anchor=\"end\">" << x1 << " ms</text>\n"
       << "<text x=\"" << L - 6 << "\" y=\"" << T + 4 << "\" text-anchor=\"end\">1</text><text x=\"" << L - 6
       << "\" y=\"" << H - B << "\" text-anchor=\"end\">0</text>\n";
    std::vector<const StudyRow*> front;
    for (const auto& r : rows) {
        os << "<circle cx=\"" << X(r.msFrame) << "\" cy=\"" << Y(r.finalIou) << "\" r=\"4\" fill=\""
           << (r.pareto ? "#c03020" : "#6080a0") << "\"><title>" << r.setting << "</title></circle>\n"
           << "<text x=\"" << X(r.msFrame) + 6 << "\" y=\"" << Y(r.finalIou) - 4 << "\" font-size=\"9\">" << r.setting
           << "</text>\n";
        if (r.pareto) front.push_back(&r);
    }
    std::sort(front.begin(), front.end(), [](const StudyRow* a, const StudyRow* b) { return a->msFrame < b->msFrame; });
    os << "<polyline fill=\"none\" stroke=\"#c03020\" points=\"";
    for (auto* r : front) os << X(r->msFrame) << "," << Y(r->finalIou) << " ";
    os << "\"/>\n</svg>\n";
    writeAtomically((fs::path(dir) / "study.svg").string(), [&](const std::string& tmp) {
        std::ofstream f(tmp);
        f << os.str();
        if (!f.flush()) CLOUD_THROW(IoError, qpath(tmp) << ": write failed");
    });
}

std::vector<StudyRow> runStudy(const Scene& scene, const std::vector<Variation>& vars, const std::string& dir) {
    const auto grid = settingGrid(vars);
    std::error_code ec;
    fs::create_directories(dir, ec);
    std::vector<StudyRow> rows;
    for (std::size_t k = 0; k < grid.size(); ++k) {
        Scene sc = scene;
        sc.params.set("output.vdb", "false");
        sc.params.set("output.metrics", "true");
        sc.params.set("output.checkpoint_every", "0");
        for (const auto& a : grid[k]) sc.params.setAssignment(a, "--vary");
        RunOptions o;
        o.outDir = (fs::path(dir) / runName(k)).string();
        runScene(sc, o);
        writeAtomically((fs::path(o.outDir) / "setting.txt").string(),
                        [&](const std::string& tmp) { std::ofstream(tmp) << join(grid[k]) << "\n"; });
        rows.push_back(summariseRun(o.outDir, join(grid[k])));
    }
    markPareto(rows);
    writeStudy(rows, dir);
    return rows;
}

std::vector<std::string> studyJobs(const std::string& cli, const std::string& scenePath,
                                   const std::vector<Variation>& vars, const std::string& dir) {
    std::vector<std::string> jobs;
    const auto grid = settingGrid(vars);
    for (std::size_t k = 0; k < grid.size(); ++k) {
        const std::string out = (fs::path(dir) / runName(k)).string();
        std::string sets;
        for (const auto& a : grid[k]) sets += " --set " + a;
        jobs.push_back("mkdir -p '" + out + "' && echo '" + join(grid[k]) + "' > '" + out + "/setting.txt' && '" + cli +
                       "' simulate '" + scenePath + "' -o '" + out +
                       "' -q --set output.vdb=false --set output.checkpoint_every=0" + sets);
    }
    return jobs;
}

std::vector<StudyRow> mergeStudy(const std::string& dir) {
    std::vector<std::string> runs;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec))
        if (e.is_directory() && e.path().filename().string().rfind("run_", 0) == 0) runs.push_back(e.path().string());
    if (ec) CLOUD_THROW(IoError, qpath(dir) << ": cannot list (" << ec.message() << ")");
    std::sort(runs.begin(), runs.end());
    std::vector<StudyRow> rows;
    for (const auto& r : runs) {
        std::ifstream is((fs::path(r) / "setting.txt").string());
        std::string setting;
        if (!std::getline(is, setting)) CLOUD_THROW(IoError, qpath(r) << ": no setting.txt (not a study run?)");
        rows.push_back(summariseRun(r, setting));
    }
    if (rows.empty()) CLOUD_THROW(ValueError, qpath(dir) << ": no run_* directories to merge");
    markPareto(rows);
    writeStudy(rows, dir);
    return rows;
}

}  // namespace cloud
