// A 2D KD-tree for the nearest point within a bound: nanoflann 1.4's tree (the one MRPT's
// kdTreeClosestPoint2D builds, leaves of 10 points), rebuilt here with its points stored in tree order.
//
// Why not nanoflann itself: the cloud SLAM builds one over tens of thousands of points at every
// keyframe and searches it a thousand times a scan, and nanoflann reaches each point through an index
// array (a cache miss per point, in the build's partitions and in every leaf). This tree makes the same
// splits and keeps the same permutation (the same float arithmetic, comparisons and swaps, in the same
// order), with the points moved along with their indices: the search visits the same nodes in the same
// order and returns the same point, ties included, as nanoflann's search with the bound as its
// initial worst distance (test_slam_kd_tree.py compares the two).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace offload_nav
{
class KdTree2
{
   public:
	using Point = std::array<float, 2>;
	static constexpr size_t kLeafMaxSize = 10;	// MRPT's

	// Builds over pts (any previous tree is dropped).
	void build(const std::vector<Point>& pts);
	bool empty() const { return nodes_.empty(); }
	// The nearest point to (x, y) whose squared distance is below max_d2 (the first found on a tie, as
	// nanoflann finds it): its index in the points built over and the squared distance.
	bool nearest(float x, float y, float max_d2, size_t& index, float& d2) const;

   private:
	struct Bound
	{
		float low, high;
	};
	using Box = std::array<Bound, 2>;
	struct Node
	{
		// a leaf: points [left, right); an inner node: children child1, child2 (-1 for a leaf)
		int32_t child1 = -1, child2 = -1;
		uint32_t left = 0, right = 0;
		int divfeat = 0;
		float divlow = 0, divhigh = 0;
	};
	int32_t divide(size_t left, size_t right, Box& box);
	void middle_split(size_t ind, size_t count, size_t& index, int& cutfeat, float& cutval, const Box& box);
	void min_max(size_t ind, size_t count, int dim, float& lo, float& hi) const;
	void plane_split(size_t ind, size_t count, int cutfeat, float cutval, size_t& lim1, size_t& lim2);
	void swap(size_t a, size_t b);
	void search(int32_t node, const float* q, float mindistsq, std::array<float, 2>& dists, float& worst,
				uint32_t& best, bool& found) const;

	// A point in tree order with its index in the points built over: moved as one by the partitions.
	struct Entry
	{
		float xy[2];
		uint32_t index;
	};
	std::vector<Entry> pts_;
	std::vector<Node> nodes_;
	int32_t root_ = -1;
	Box root_box_{};
};
}  // namespace offload_nav
