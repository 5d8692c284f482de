// libcloud/control/arrival.h - what control.approach = arrive needs besides the per-particle force
// (libcloud/control/control.h arrivalVelocity): the fill guide, a field of the distance to the
// target's unfilled parts that steers the cloud inside the target from where it is full to
// where it is missing, and the travel speed that brings the cloud to a target by its arrival
// frame. Host code over plain arrays, shared by both backends (the CUDA simulation uploads
// the guide as it uploads a target).
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "libcloud/control/control.h"
#include "libcloud/geometry/sdf_field.h"
#include "libcloud/core/vec.h"

namespace cloud {

struct FillGuideSettings {
    float spacing = 0.037f;  ///< particle lattice spacing d, m: the guide's cell size
    /// A cell inside the target (at least `depth` cells deep) is unfilled where its 3x3x3 neighbourhood
    /// holds less than this fraction of the particles a lattice fill puts there.
    float holeFraction = 0.5f;
    /// Cells whose centre lies at least this many cells inside the target can be unfilled.
    float depth = 0.5f;
    /// ... and the cells inside it with no such deep cell within this many cells along each
    /// axis: the parts too thin to hold one (the bunny's ears, a teapot's spout and handle),
    /// which a fill at the spacing still reaches. 0: only the deep cells.
    int thinReach = 1;
    /// Paths through cells outside the target cost this many times their length, so that the
    /// guide leads through the target (along a limb) rather than across free space.
    float outsideCost = 3.f;
    /// The target counts as formed (no guide: the cloud comes to rest) while its unfilled cells
    /// are at most this fraction of the cells inside it: single cells that open and close as
    /// the cloud settles would otherwise keep it stirring.
    float formedFraction = 0.01f;
    /// The cloud slows as the unfilled cells fall from this fraction to formedFraction (lower:
    /// a thin target's far parts keep filling at speed; at 0.3 the arrival suite's torus still
    /// fills at its last frame, docs/READINGS.md).
    float slowFraction = 0.1f;
    /// control.fill_patience in frames: when the unfilled share has not fallen by
    /// kFillProgress for this long, the fill drive fades out over as long again (0 = never).
    float patienceFrames = 30.f;
    /// control.fill_length, m: the fill speed falls off linearly within this of a hole. A cell
    /// that holds less than sendFraction of its share of the fill sends its cloud on slower,
    /// from 0 at holeFraction to the full speed at sendFraction, so that the parts the cloud
    /// arrives through are not drained into the ones it fills last (0 = every cell at the full
    /// speed).
    float fillLength = 0.f;
    /// At 1 (the full speed only from a full fill) a growing cloud, thinner than its fill
    /// everywhere, is held back: scene 1 of docs/REPRODUCTION.md ends at IoU 0.857 against
    /// 0.886 at 0.7 (docs/READINGS.md).
    float sendFraction = 0.7f;
    std::size_t maxCells = std::size_t(1) << 23;  ///< the cell grows when the target's box needs more
    /// m^3 (control.fill_clump): unfilled cells linked over at least this volume are a clump, a
    /// part the cloud has not reached (the far tip of a target beside the source), too few cells
    /// to count against formedFraction. A target with a clump is not formed (0: no clumps).
    float clumpVolume = 0.f;
    /// Unfilled cells at most this many cells apart along each axis are linked: a far part the
    /// cloud has partly reached reads as unfilled cells with a filled one or two between them
    /// (1: the 26-neighbourhood).
    int clumpGap = 2;
    /// The fill speed's share while a clump is filled (clumpScaleFor).
    float clumpScale = 0.5f;
    /// A target formed but for a clump fills it from the cells holding more than their share:
    /// a cell sends its cloud from 0 at clumpSendFrom of its share to the full speed at
    /// clumpSendFull, and the rest of the cloud stays where it is.
    float clumpSendFrom = 1.f, clumpSendFull = 1.2f;
};

struct FillGuide {
    /// Distance (m) to the nearest unfilled cell of the target along the cheapest path of
    /// cells, with its unit gradient (pointing away from the holes); null when the target is
    /// formed (FillGuideSettings::formedFraction).
    std::shared_ptr<const SdfField> field;
    /// The cells that can be unfilled (FillGuideSettings::depth, thinReach), and those that are.
    std::size_t insideCells = 0, holeCells = 0;
    /// The largest linked set of unfilled cells (searched only while they are at most
    /// slowFraction of the cells), whether it is a clump (FillGuideSettings::clumpVolume), and
    /// whether the field sends the cloud to it from the cells over their share (the target reads
    /// formed but for the clump).
    std::size_t largestClump = 0;
    bool clump = false, clumpFill = false;
};

/// The fill guide of the cloud `x` (n positions, m) for `target`. `fillCount` is the number of
/// particles the cloud is steered to (the target's lattice fill, 0 = unknown): a cell's share
/// of it, estimated from its depth, is scaled so that the cells' shares add up to it. A target
/// whose lattice holds fewer points than its volume over d^3 (a box 12.9 spacings wide holds
/// 12^3, 81%) is then not left with holes its count can never close.
FillGuide buildFillGuide(const SdfFieldView& target, const Vec3f* x, std::size_t n, const FillGuideSettings& s,
                         std::size_t fillCount = 0);

/// The fill speed's share for a guide (ArrivalSteer::fillScale): 1 while more than
/// FillGuideSettings::slowFraction of the target's cells are unfilled, falling linearly to 0
/// at formedFraction. `settle` (settleShareFor) below 1 raises the share that counts as formed
/// toward slowFraction: as its target's frames end, a cloud that is nearly formed comes to
/// rest, while one that still lacks more than slowFraction fills on (its shape matters more).
float fillScaleFor(const FillGuide& g, const FillGuideSettings& s, float settle = 1.f);

/// The fill speed's share for a guide with a clump, where fillScaleFor gives 0 (the target reads
/// formed but for it): clumpScale, falling with `settle` as fillScaleFor's formed share rises;
/// 0 without a clump.
float clumpScaleFor(const FillGuide& g, const FillGuideSettings& s, float settle = 1.f);

/// How much the unfilled share of a target's cells must fall to count as progress.
constexpr float kFillProgress = 0.005f;

/// The fill speed's share that control.fill_patience leaves (1 while filling progresses),
/// updating the progress `p` (its bestUnfilled and improvedFrame; reset them when a target
/// starts) with guide `g` built at `frame`. Once the unfilled share has not fallen by
/// kFillProgress for patienceFrames, the share falls linearly to 0 over as many frames: where
/// the cloud cannot fill the rest (parts thinner than the kernel, cells that open and close
/// as it settles), it comes to rest instead of stirring on.
float fillPatienceFor(ArrivalSteer& p, const FillGuide& g, int frame, const FillGuideSettings& s);

/// How far from its settle a target is on `frame` (fillScaleFor's `settle`; the fill guide
/// is rebuilt every `every` frames, and the share holds until the next rebuild): 1 until
/// 1.5 settleFrames before `endFrame`, falling linearly to 0 at settleFrames before it, so that
/// the cloud comes to rest in the last settleFrames of its target's frames; 1 when
/// settleFrames is 0.
float settleShareFor(int frame, int endFrame, float settleFrames, int every);

/// The largest signed distance (m) of the positions to the target (0 when all are inside).
float farthestFrom(const SdfFieldView& target, const Vec3f* x, std::size_t n);

/// The travel speed (m/s) that brings a cloud whose farthest particle is `distance` m from the
/// target in `seconds`: `travelShare` of them travel (control.travel_share), the rest the
/// approach's slow end and the fill; at least `minSpeed` and at most `maxSpeed`. `late` is
/// set when `maxSpeed` is too slow for it.
float approachSpeedFor(float distance, float seconds, float travelShare, float minSpeed, float maxSpeed,
                       bool* late = nullptr);

/// The fill speed (m/s) for a target whose lattice fill holds `fillCount` particles at
/// `spacing` m, formed in the share of `seconds` that travel leaves (1 - travelShare): the
/// radius of a sphere of the target's volume over that time, at most `maxSpeed` and at
/// least `minSpeed` (control.fill_speed, which wins where the two cross; 0: no fill drive).
/// Cloud arrives through one side of a target and flows on inside it to the far parts: a
/// large target in a short shot needs a faster fill than a small one (a 1.6 m^3 cumulus in
/// 60 frames fills at 0.72 m/s), while every target of the arrival suite and of
/// docs/REPRODUCTION.md (2.1 m^3 in 120 frames at most) fills at control.fill_speed.
float fillSpeedFor(std::size_t fillCount, float spacing, float seconds, float travelShare, float minSpeed,
                   float maxSpeed);

/// The settle (s) of a target whose lattice fill holds `fillCount` particles at `spacing` m,
/// `seconds` from its start to its arrival frame, filled at `fillSpeed` (fillSpeedFor), with
/// `spareSeconds` more to the end of its frames: the time that (1 - travelShare) seconds and
/// the spare ones leave once the fill has crossed the target's radius, at most `settleTime`
/// (control.settle_time). A shot with time to spare ends at rest; one whose fill had to be
/// raised to form its target in time (a large target in a short shot) fills to its end,
/// since its shape matters more than its rest.
float settleSecondsFor(std::size_t fillCount, float spacing, float seconds, float travelShare, float fillSpeed,
                       float settleTime, float spareSeconds = 0.f);

}  // namespace cloud
