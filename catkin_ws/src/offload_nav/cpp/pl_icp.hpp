// Point-to-line ICP (Censi's PL-ICP family) on 2D points with normals, over a KD-tree (kd_tree.hpp).
//
// Why not only mrpt::slam::CICP: its point-to-point residuals are biased by how a scan samples a wall
// (the pairs slide with the sampling pattern), which costs centimetres per scan on real 1-degree
// lasers; point-to-line residuals do not penalise sliding along a wall. CICP stays the coarse stage
// for loop closures, where the initial guess is far off (graph_slam.cpp).
#pragma once

#include <mrpt/maps/CSimplePointsMap.h>
#include <mrpt/math/CMatrixFixed.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/slam/CICP.h>

#include "kd_tree.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace offload_nav
{
using Point2 = std::array<float, 2>;

// Unit normals of an ordered 2D point sequence (a scan's hits in beam order): a line fit over the
// neighbours within `half` places that lie on the same surface. ok = 0 where the points do not form a
// line (corners, clutter, isolated returns).
void line_normals(const std::vector<Point2>& pts, const std::vector<float>& spacing, int half,
				  std::vector<Point2>& normals, std::vector<uint8_t>& ok);

// A reference cloud with normals.
struct NormalCloud
{
	std::vector<Point2> xy;	 // the points, x and y side by side (what the search reads)
	std::vector<Point2> normals;
	std::vector<uint8_t> ok;
	NormalCloud() = default;
	// A copy builds its own search tree and points map (both refer to their cloud).
	NormalCloud(const NormalCloud& o) : xy(o.xy), normals(o.normals), ok(o.ok) {}
	NormalCloud& operator=(const NormalCloud& o)
	{
		xy = o.xy, normals = o.normals, ok = o.ok;
		tree_.reset();
		map_.reset();
		return *this;
	}
	void clear();
	void add(const std::vector<Point2>& pts, const std::vector<Point2>& normals, const std::vector<uint8_t>& ok,
			 const mrpt::poses::CPose2D& pose);
	// Room for n points in all (add() appends): one allocation for a reference built of many keyframes.
	void reserve(size_t n)
	{
		xy.reserve(n);
		normals.reserve(n);
		ok.reserve(n);
	}
	void finish()
	{
		tree_.reset();
		map_.reset();
	}
	size_t size() const { return normals.size(); }
	// The nearest point to (x, y) if its squared distance is below max_d2: its index and squared
	// distance. The tree is the one MRPT's kdTreeClosestPoint2D builds over these points (nanoflann's,
	// same leaf size: KdTree2), and the search is that one with the bound as its initial worst distance: it
	// finds the same point whenever that point is closer than the bound, pruning the rest (a scan
	// point far from the map costs a few nodes, not a descent to the nearest wall).
	bool nearest(float x, float y, float max_d2, size_t& index, float& d2) const;
	// The points as an MRPT points map, built on first use (MRPT's CICP aligns against it, on a fallback).
	const mrpt::maps::CSimplePointsMap& points_map() const;

   private:
	mutable std::unique_ptr<KdTree2> tree_;
	mutable std::unique_ptr<mrpt::maps::CSimplePointsMap> map_;
};

struct PlIcpOptions
{
	double max_pair_dist = 0.3;	 // initial pairing distance (m), halved on convergence ...
	double min_pair_dist = 0.1;	 // ... down to this
	double huber = 0.05;		 // residuals beyond this (m) are down-weighted
	int max_iterations = 40;
	// Prior on the guess (std, m and rad; <= 0: none): keeps the guess along directions the scan
	// leaves unconstrained (a corridor's axis).
	double prior_std_xy = 0;
	double prior_std_phi = 0;
};

struct PlIcpResult
{
	mrpt::poses::CPose2D pose;
	double goodness = 0;  // fraction of scan points paired within min_pair_dist at the end
	size_t paired = 0;
	mrpt::math::CMatrixDouble33 hessian;  // J^T W J / huber^2 of the line residuals (no prior)
	bool converged = false;
};

// Pose of `scan` (points in its own frame) in the frame of `ref`, starting from `start`; the prior
// (PlIcpOptions::prior_std_*) holds it to `prior`.
PlIcpResult pl_icp(const NormalCloud& ref, const std::vector<Point2>& scan, const mrpt::poses::CPose2D& start,
				   const mrpt::poses::CPose2D& prior, const PlIcpOptions& o);

// The translational std (m) of a match in its weakest direction (see pl_icp.cpp).
double weakest_constraint(const PlIcpResult& r);

// MRPT's point-to-point CICP as the back-ends' coarse stage: brings a guess that is far off within
// PL-ICP's reach (the points are thinned already: no decimation, no covariance, no RANSAC).
void configure_coarse_icp(mrpt::slam::CICP& icp);
}  // namespace offload_nav
