// vdb/study.h - what accuracy costs in time: a scene run over a grid of settings, one
// independent run per setting, summarised as a table (and a plot with the Pareto front).
// The runs can also be printed as a job list (one shell command per line) for GNU parallel or
// a cluster scheduler; `merge` collects their output directories into the same table.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "libcloud/scene/scene.h"

namespace cloud {

/// One knob and its values ("fluid.iterations" -> {"1", "2", "4"}).
using Variation = std::pair<std::string, std::vector<std::string>>;

/// Parse "key=v1,v2,v3". @throw ValueError naming the argument and the key.
Variation parseVariation(const std::string& arg);

/// Every combination of the variations (the cartesian product), each a list of key=value.
std::vector<std::vector<std::string>> settingGrid(const std::vector<Variation>& vars);

struct StudyRow {
    std::string setting;  ///< "key=value key=value"
    double particles = 0, msFrame = 0, finalIou = 0, coverage = 0, leakage = 0, densityError = 0;
    int framesToIou90 = -1;  ///< first frame with IoU >= 0.9, -1 if never
    double peakMomentum = 0, finalMomentum = 0;
    std::vector<std::pair<std::string, double>> msStage;  ///< per frame
    bool pareto = false;                                  ///< no other row is both faster and more accurate (IoU)
};

/// Summarise one run directory: `setting` as given, numbers from DIR/metrics.csv.
StudyRow summariseRun(const std::string& runDir, const std::string& setting);

/// Mark the Pareto front (ms/frame down, final IoU up).
void markPareto(std::vector<StudyRow>& rows);

/// Write DIR/study.csv and DIR/study.svg (IoU against ms/frame, front marked).
void writeStudy(const std::vector<StudyRow>& rows, const std::string& dir);

/// Run every setting in-process into DIR/run_NNN (frames and VDB output off unless asked),
/// each directory also holding setting.txt; returns the summarised rows.
std::vector<StudyRow> runStudy(const Scene& scene, const std::vector<Variation>& vars, const std::string& dir);

/// The same runs as shell commands, one a line (SCENE is the scene path as given).
std::vector<std::string> studyJobs(const std::string& cli, const std::string& scenePath,
                                   const std::vector<Variation>& vars, const std::string& dir);

/// Collect DIR/run_*/ (setting.txt + metrics.csv) into rows.
std::vector<StudyRow> mergeStudy(const std::string& dir);

}  // namespace cloud
