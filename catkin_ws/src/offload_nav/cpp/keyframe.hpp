// What the SLAM back-ends (particle_slam.hpp, graph_slam.hpp) share above the scan helpers: the options
// they have in common, the keyframe (a scan kept as part of the map), when a new one is due and which
// recent ones a scan is matched against.
#pragma once

#include <mrpt/core/bits_math.h>
#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/poses/CPose2D.h>

#include "pl_icp.hpp"
#include "scan_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace offload_nav
{
// The options every back-end has; the defaults are the shipped inis' (config/slam_<method>.ini, which
// test_slam_core.py compares with them).
struct BackendOptions
{
	double resolution = 0.05;
	double initial_extent = 20;	 // m, the grid's first square (it grows)
	// Keyframe when the pose moved this far / turned this much since the last keyframe (0 = derived:
	// a fraction of the median hit range, so short scans get dense keyframes and long scans sparse).
	double keyframe_distance = 0;
	double keyframe_angle_deg = 10;
	// Fraction of the median hit range between keyframes when keyframe_distance = 0.
	double keyframe_range_fraction = 0.15;
	// A scan's reference: the keyframes of the last local_map_reach x (median hit range) metres of
	// path, at most local_map_max_keyframes of them.
	double local_map_reach = 1.8;
	int local_map_max_keyframes = 40;
	// Beams at most this many cells apart are inserted (ScanGeometry::insertion_range).
	double beam_gap_cells = 4;
	// Scans whose share of hits is below this (of their beams) are not matched: odometry only.
	double min_hit_fraction = 0.05;
	// Scans whose range_max lies within this many grid cells are not matched: odometry only
	// (reaches_far_enough).
	double min_match_range_cells = 30;
	// Matches accepted when at least this fraction of the scan's points pair up.
	double min_goodness = 0.5;
	LaserMount laser;
};

struct Keyframe
{
	std::vector<float> ranges;	// as given (for rendering)
	double angle_min, angle_inc, range_min, range_max;
	std::vector<Point2> pts;  // thinned hits, base frame (for matching)
	std::vector<Point2> nrm;  // their line normals
	std::vector<uint8_t> nok;
	double path;   // path length at this keyframe (m)
	double reach;  // median range of its hits (m)
};

// The keyframe of one scan: its ranges and, with keep_points, its matching points `pts` (scan_points',
// with their `spacing`) and their line normals; without, no points (a scan never matched is no
// reference either).
Keyframe make_keyframe(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
					   double range_max, std::vector<Point2>&& pts, const std::vector<float>& spacing,
					   bool keep_points, double path, double reach);

// Writes a keyframe's scan into `g` with the base at `pose` (render_scan).
void render_keyframe(mrpt::maps::COccupancyGridMap2D& g, const Keyframe& kf, const BackendOptions& o,
					 const mrpt::poses::CPose2D& pose);

inline double norm_xy(const mrpt::poses::CPose2D& p) { return std::hypot(p.x(), p.y()); }

// Whether the pose moved far enough from the last keyframe for a new one: `distance` m (0: `fraction`
// of the scan's median hit range `reach`, clamped to [2 cells, 1 m]) or `angle_deg`.
inline bool keyframe_due(const mrpt::poses::CPose2D& since_last, double distance, double fraction, double reach,
						 double resolution, double angle_deg)
{
	const double d = distance > 0 ? distance : std::clamp(fraction * reach, 2 * resolution, 1.0);
	return norm_xy(since_last) >= d || std::abs(since_last.phi()) >= mrpt::DEG2RAD(angle_deg);
}

// First of the keyframes that end at `last` and span at most reach_factor x (last's reach) metres of
// path, at most max_keyframes of them: the recent stretch a scan is matched against.
inline size_t recent_keyframes_start(const std::vector<Keyframe>& kfs, size_t last, double reach_factor,
									 int max_keyframes)
{
	const double len = reach_factor * kfs[last].reach;
	size_t i = last;
	while (i > 0 && last - i + 1 < size_t(max_keyframes) && kfs[last].path - kfs[i - 1].path <= len) --i;
	return i;
}
}  // namespace offload_nav
