// libcloud/core/scratch.h - the scratch memory of the whole-array passes by name.
//
// The phase round (libcloud/phase/phase_step.h), the splat (libcloud/splat/splat_step.h) and the
// device's selection (cuda/device_ops.cuh) take scratch arrays from their Ops by slot:
// `ops.scratch<T>(Scratch::SiteKey, n)`. Every slot is named once in this list; a helper
// that takes a block of consecutive slots (a sort, a kind's records) is given the block's
// first name and the list reserves the block's size after it, so no two users share a slot.
// Contents are not kept between calls.
#pragma once

#include "libcloud/core/platform.h"

namespace cloud {

/// Slots in a block: cellsOf (phase_step.h) sorts the sites and finds their cells in 7;
/// a kind of transition (startKind, finishKind) takes those and 5 more; uniqueKeys
/// (splat_step.h) sorts and deduplicates keys in 6.
constexpr int kCellsSlots = 7;
constexpr int kKindSlots = kCellsSlots + 5;
constexpr int kUniqueSlots = 6;

enum class Scratch : int {
    // phase_step.h: the sites
    SiteFlagCondense,
    SiteFlagEvaporate,
    SiteKey,
    CondenseSites,
    EvaporateSites,
    Budget,
    Removed,
    AirUsed,
    AirCloudDensity,
    CloudSortedP,
    CloudSortedMass,
    // phase_step.h: each kind's cells, records, counts, quotas and offsets
    CondenseKind,
    CondenseKindLast = CondenseKind + kKindSlots - 1,
    EvaporateKind,
    EvaporateKindLast = EvaporateKind + kKindSlots - 1,
    // phase_step.h: the next state
    RemovedList,
    NewOf,
    TailFlags,
    TailList,
    AirKeep,
    AirKeepAt,
    // splat_step.h
    SplatCellKeys,
    SplatOccupied,
    SplatOccupiedLast = SplatOccupied + kUniqueSlots - 1,
    SplatDilated,
    SplatBricks,
    SplatBricksLast = SplatBricks + kUniqueSlots - 1,
    SplatColumns,
    SplatValues,
    SplatCoords,
    SplatKeep,
    SplatKeptAt,
    SplatKeptValues,
    SplatKeptCoords,
    // cuda/device_ops.cuh: select
    SelectIota,
    SelectCount,
    Count
};

/// Slot k of the block that starts at `s`.
CLOUD_HD_INLINE constexpr Scratch operator+(Scratch s, int k) { return Scratch(int(s) + k); }

/// The hashed cell grids an Ops builds (Ops::grid): the air parcels and the cloud of a phase
/// round.
enum class GridSlot : int { Air, Cloud, Count };

}  // namespace cloud
