// The scan helpers every SLAM back-end uses: which readings are hits, the distances derived from a
// scanner (ScanGeometry), a scan's points in the base frame, and writing a scan into an occupancy grid.
//
// Every threshold that depends on the scanner is derived from the scan here: nothing is tuned to one
// laser.
#pragma once

#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/poses/CPose2D.h>

#include "pl_icp.hpp"

#include <cmath>
#include <cstddef>
#include <memory>
#include <vector>

namespace offload_nav
{
// Scanner-derived quantities for one scan (see derive()).
struct ScanGeometry
{
	double angle_increment = 0;	 // |rad| between beams
	double range_max = 0;
	double insertion_range = 0;	 // rays written into the grid up to this range (m)
	double point_spacing = 0;	 // matching points thinned to this spacing (m)
	// Beams stay within `beam_gap_cells` cells of each other up to insertion_range: farther, one
	// beam per several cells leaves holes and the angular error of a beam exceeds a cell.
	static ScanGeometry derive(double angle_increment, double range_max, double resolution,
							   double beam_gap_cells);
};

// The laser's pose on the base.
struct LaserMount
{
	double x = 0, y = 0, yaw = 0;
};

// REP 117 ranges: a hit is finite and in [range_min, range_max); "no return within range_max" is +inf
// or a reading at / beyond range_max (NaN fails r > 0).
inline bool is_hit(float r, double rmin, double rmax) { return std::isfinite(r) && r >= rmin && r < rmax; }
inline bool is_no_return(float r, double rmax) { return r > 0 && (std::isinf(r) || r >= rmax); }

// The q-quantile (0..1) of a scan's hit ranges (no hits: `none`); q = 0.5: how far the scanner
// typically sees here.
double hit_range_quantile(const float* ranges, size_t n, double rmin, double rmax, double q, double none);

// Whether a scan is matched at all: a scanner whose range_max is within `min_cells` grid cells (a
// scan clipped to 1.2 m at 5 cm cells, with min_cells 30) sees no wall far enough to pin its heading
// on (a lever of about a metre) nor any wall's end: matching such scans pulled the pose back along
// every corridor (0.4-1.8 m in 60 s where odometry stayed within 0.05-0.2 m), so they are mapped at
// the odometry pose. A property of the scanner, not of the place: a real laser facing a near wall is
// still matched. min_cells <= 0: every scan is matched.
inline bool reaches_far_enough(double range_max, double resolution, double min_cells)
{
	return !(min_cells > 0) || range_max > min_cells * resolution;
}

// cos and sin of each beam's angle angle_min + i * angle_inc, i < n: a scanner's angles repeat scan after
// scan, so they are computed once (per thread, for the last few geometries), with the same arithmetic.
struct BeamTrig
{
	size_t n = 0;
	double angle_min = 0, angle_inc = 0;
	std::vector<double> cos, sin;
};
const BeamTrig& beam_trig(size_t n, double angle_min, double angle_inc);

// A scan's hits as points in the base frame, thinned to geo.point_spacing (beam order); n_hits counts
// every hit; `spacing` gets each point's expected distance to the next on a surface.
std::vector<Point2> scan_points(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
								double range_max, const ScanGeometry& geo, const LaserMount& laser, size_t& n_hits,
								std::vector<float>* spacing);

// Thin rays from a laser whose beams are more than a cell apart at the range they hit leave holes in
// the walls (0.5-degree beams at 9.5 m, 5 cm cells: 22 of a wall's 36 rows after one scan). This
// marks the cells between consecutive hits on one surface (no farther apart than 2.5 beam gaps) as
// occupied, with the weight of a hit; hits within a cell of each other need nothing. `laser` is the
// laser's pose in the grid's frame; hits beyond `ray_limit` are not walls the grid shows.
void fill_wall_gaps(mrpt::maps::COccupancyGridMap2D& g, const float* ranges, size_t n, double angle_min,
					double angle_inc, double range_min, double range_max, double ray_limit,
					const mrpt::poses::CPose2D& laser);

// An empty grid (a square of `extent` m about the origin; it grows as scans need) with the insertion
// options render_scan expects.
std::unique_ptr<mrpt::maps::COccupancyGridMap2D> new_render_grid(double resolution, double extent);

// Writes one scan into `g` with the base at `pose`: rays up to the insertion range (ScanGeometry),
// "no return" and farther hits clear up to it, gaps along walls filled (fill_wall_gaps).
void render_scan(mrpt::maps::COccupancyGridMap2D& g, const std::vector<float>& ranges, double angle_min,
				 double angle_inc, double range_min, double range_max, double resolution, double beam_gap_cells,
				 const LaserMount& laser, const mrpt::poses::CPose2D& pose);
}  // namespace offload_nav
