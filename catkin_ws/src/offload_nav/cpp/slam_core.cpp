// offload_nav._slam_core: one 2D grid-SLAM core over MRPT, exposed to Python with pybind11.
//
// The same object serves the ROS node and the in-process RL training environment, so it is built for
// many cheap process() calls, fast numpy export of the grid and resets that free everything.
//
// Two MRPT back-ends, chosen at construction:
//   "icp"  mrpt::slam::CMetricMapBuilderICP   (scan-to-map ICP starting from the odometry prior; fast)
//   "rbpf" mrpt::slam::CMetricMapBuilderRBPF  (Rao-Blackwellised PF; the shipped ini selects
//          PF_algorithm = pfOptimalProposal, i.e. gmapping-like ICP-refined proposals)
// Options come from an MRPT .ini file loaded the way MRPT's icp-slam / rbpf-slam apps load theirs.
//
// Who writes what:
//   * The MRPT builders own localisation and their point maps (ICP reference, RBPF proposals); they see a
//     scan in which only real hits are valid.
//   * The occupancy grids are written by this class, never by the builders (their
//     genericMapParams.enableObservationInsertion is forced off). Right after a builder inserts a keyframe,
//     the same scan is inserted into the grid(s) at the pose(s) the builder used, with two fixes:
//       1. "no return within range_max" beams (+inf or >= range_max) are made valid rays of length
//          range_max, with the grid's maxDistanceInsertion lowered to min(ini value, range_max) for that
//          insertion: MRPT then clears free space up to range_max and, since the ray is not shorter than
//          maxDistanceInsertion, marks no occupied end cell. (MRPT's own considerInvalidRangesAsFreeSpace
//          only clears an invalid ray up to half of the previous valid range, which is not what a clipped
//          ray means; it is forced off, so NaN / -inf / < range_min beams are not free space at all.)
//       2. exact beam angles: COccupancyGridMap2D's ray caster steps aperture/N between beams while MRPT's
//          point clouds step aperture/(N-1). The builder's scan uses aperture=(N-1)*inc (points exact),
//          the grid's scan uses aperture=N*inc with the sensor yaw shifted accordingly (rays exact), so
//          beam i is at angle_min + i*angle_increment in both; otherwise grid rays drift by up to one beam
//          (0.5 deg: 10 cm at 12 m) across a 360-degree scan.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <mrpt/version.h>

#include "graph_slam.hpp"

#include <mrpt/bayes/CParticleFilter.h>
#include <mrpt/config/CConfigFileMemory.h>
#include <mrpt/maps/CMultiMetricMap.h>
#include <mrpt/maps/CMultiMetricMapPDF.h>
#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/maps/CSimpleMap.h>
#include <mrpt/maps/CSimplePointsMap.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CActionRobotMovement2D.h>
#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/poses/CPose3D.h>
#include <mrpt/poses/CPose3DPDF.h>
#include <mrpt/poses/CPose3DPDFParticles.h>
#include <mrpt/poses/CPosePDFGaussian.h>
#include <mrpt/random/RandomGenerators.h>
#include <mrpt/slam/CICP.h>
#include <mrpt/slam/CMetricMapBuilderICP.h>
#include <mrpt/slam/CMetricMapBuilderRBPF.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#if MRPT_VERSION < 0x250
#error "offload_nav._slam_core needs MRPT >= 2.5 (Debian 12 ships 2.5.8, Debian 13 ships 2.14)"
#endif

namespace py = pybind11;

// CMetricMapBuilderICP keeps every keyframe's sensory frame (SF_Poses_seq, a private CSimpleMap) and
// every pose (m_estRobotPath) for the life of the map, only for getCurrentlyBuiltMap() and its debug
// image: ~16 kB per keyframe, 200 MB over 30 simulated minutes, far beyond the maps. We never read
// them back, so they are emptied after each scan. There is no public way to do so; an explicit
// template instantiation may name a private member (the access-check exemption of the standard,
// [temp.spec.general]), which is the well-defined way to reach them.
namespace icp_private
{
using mrpt::slam::CMetricMapBuilderICP;
template <typename Tag, typename Tag::type M>
struct Expose
{
	friend typename Tag::type member(Tag) { return M; }
};
struct Keyframes
{
	using type = mrpt::maps::CSimpleMap CMetricMapBuilderICP::*;
	friend type member(Keyframes);
};
struct Path
{
	using type = std::deque<mrpt::math::TPose2D> CMetricMapBuilderICP::*;
	friend type member(Path);
};
template struct Expose<Keyframes, &CMetricMapBuilderICP::SF_Poses_seq>;
template struct Expose<Path, &CMetricMapBuilderICP::m_estRobotPath>;
inline mrpt::maps::CSimpleMap& keyframes(CMetricMapBuilderICP& b) { return b.*member(Keyframes{}); }
inline std::deque<mrpt::math::TPose2D>& path(CMetricMapBuilderICP& b) { return b.*member(Path{}); }
}  // namespace icp_private

using mrpt::maps::CMultiMetricMap;
using mrpt::maps::COccupancyGridMap2D;
using mrpt::maps::TSetOfMetricMapInitializers;
using mrpt::obs::CObservation2DRangeScan;
using mrpt::poses::CPose2D;
using mrpt::poses::CPose3D;

namespace
{
constexpr double kTwoPi = 6.283185307179586;

// Occupancy probability (not MRPT's "freeness") for every possible 8-bit cell value. MRPT cells hold
// log-odds of being FREE: l2p(cell) is p(free), so occupancy is 1 - l2p; cell == 0 is exactly 0.5.
template <typename cell_t>
float occupancy_of(cell_t c)
{
	return 1.0f - COccupancyGridMap2D::l2p(c);
}

struct OccLut
{
	std::array<float, 256> p{};
	OccLut()
	{
		for (int v = -128; v < 128; ++v)
			p[static_cast<uint8_t>(static_cast<int8_t>(v))] =
				occupancy_of(static_cast<COccupancyGridMap2D::cellType>(v));
	}
};

std::string read_text_file(const std::string& path)
{
	std::ifstream f(path);
	if (!f) throw std::invalid_argument("MRPT ini file not found or unreadable: '" + path + "'");
	std::stringstream ss;
	ss << f.rdbuf();
	return ss.str();
}

// All occupancy grids in a multi-metric map (normally exactly one).
std::vector<COccupancyGridMap2D::Ptr> grids_of(const CMultiMetricMap& mm)
{
	std::vector<COccupancyGridMap2D::Ptr> out;
	for (size_t i = 0;; ++i)
	{
		auto g = mm.mapByClass<COccupancyGridMap2D>(i);
		if (!g) break;
		out.push_back(g);
	}
	return out;
}
}  // namespace

struct SlamCoreOptions
{
	std::string method = "icp";
	std::string ini_path;
	std::string section = "MappingApplication";
	std::string icp_section = "ICP";
	std::string motion_section = "MotionModel";
	double resolution = 0;	// <= 0: keep the ini value
	double map_size = 0;  // <= 0: keep the ini extent; else initial square extent (m), grows anyway
	int particles = 0;	// <= 0: keep the ini sampleSize (rbpf only)
	double laser_x = 0, laser_y = 0, laser_z = 0, laser_yaw = 0;
	long seed = 0;	// < 0: do not reseed MRPT's global RNG (rbpf sampling)
	// true: the map frame is the odometry frame (the first scan's pose is its odometry pose), so SLAM
	// instances started at different times share one frame; false: the first pose is the origin.
	bool origin_at_odom = true;
};

class GridSlam
{
   public:
	explicit GridSlam(SlamCoreOptions o) : opts_(std::move(o))
	{
		if (opts_.method != "icp" && opts_.method != "rbpf" && opts_.method != "graph")
			throw std::invalid_argument("method must be 'icp', 'rbpf' or 'graph', got '" + opts_.method + "'");
		for (double v : {opts_.resolution, opts_.map_size, opts_.laser_x, opts_.laser_y, opts_.laser_z,
						 opts_.laser_yaw})
			if (!std::isfinite(v)) throw std::invalid_argument("non-finite construction parameter");
		// The ini is read once: reset() rebuilds from this exact text, whatever happens to the file.
		cfg_.setContent(read_text_file(opts_.ini_path));
		load_motion_model();
		build();  // throws (RuntimeError) on a bad ini: missing keys, no occupancy grid, ...
	}

	void reset()
	{
		std::lock_guard<std::mutex> lk(mtx_);
		build();
	}

	// Returns true if this scan was inserted in the map (a keyframe).
	bool process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
				 double range_max, double ox, double oy, double oyaw, double stamp)
	{
		std::lock_guard<std::mutex> lk(mtx_);
		const auto t0 = std::chrono::steady_clock::now();

		// --- odometry increment since the previous call (zero on the first: it defines the map origin)
		const CPose2D odo(ox, oy, oyaw);
		if (!have_prev_odo_ && opts_.origin_at_odom && n_updates_ == 0) build(&odo);
		// initialize(x0) stamps x0 with the wall clock, and the builder's pose extrapolator ignores
		// anything older: scan times are shifted to start just after the build (see below).
		if (!have_prev_stamp_) stamp_offset_ = mrpt::Clock::nowDouble() + 1.0 - stamp;
		CPose2D incr(0, 0, 0);
		if (have_prev_odo_) incr = odo - prev_odo_;
		prev_odo_ = odo;
		have_prev_odo_ = true;

		if (graph_)
		{
			if (n_updates_ == 0 && opts_.origin_at_odom) graph_->set_origin(odo);
			const bool ins = graph_->process(ranges, n, angle_min, angle_inc, range_min, range_max, incr, stamp);
			last_degenerate_ = graph_->last_degenerate();
			return finish_update(ins, t0, stamp);
		}

		// MRPT's pose extrapolator wants strictly increasing timestamps (it only prints a warning
		// otherwise); the stamp is used for nothing else, so repeated / backward stamps are nudged.
		double t = stamp + stamp_offset_;
		if (have_prev_stamp_ && !(t > prev_stamp_)) t = prev_stamp_ + 1e-4;
		prev_stamp_ = t;
		have_prev_stamp_ = true;
		const auto ts = mrpt::Clock::fromDouble(t);

		// --- hits: finite and in [range_min, range_max)
		const float rmin = static_cast<float>(range_min), rmax = static_cast<float>(range_max);
		std::vector<uint8_t> hit(n);
		size_t n_hits = 0, n_clear = 0;
		for (size_t i = 0; i < n; ++i)
		{
			const float r = ranges[i];
			hit[i] = std::isfinite(r) && r >= rmin && r < rmax;
			n_hits += hit[i];
			n_clear += is_no_return(r, rmax);
		}

		// --- overlap filter: matching uses only hits that land near an already mapped obstacle (at the
		// odometry-predicted pose). Point-to-point ICP pairs hits beyond the mapped extent with the map's
		// last points and drags the pose backwards. Hits outside the overlap still reach the map below.
		const CPose2D prior = to_pose2d(current_pose()) + incr;
		std::vector<uint8_t> match(hit);
		if (overlap_radius_ > 0) overlap_filter(prior, ranges, n, angle_min, angle_inc, match);

		// --- degeneracy guard: if the matched hits barely constrain some direction (a corridor seen
		// with short scans: all normals across it), ICP along that direction only follows the laser's
		// own sampling pattern, which moves with the robot, and the estimate stalls (measured: 6 m short
		// after 6.5 m of 1.2 m scans). Then we match here, keep the odometry along that direction, and
		// hand the builder the corrected increment with a scan it cannot match (it just dead-reckons).
		CPose2D fed_incr = incr;
		std::vector<uint8_t> builder_valid(match);
		last_degenerate_ = false;
		const auto n_match = static_cast<size_t>(std::count(match.begin(), match.end(), 1));
		// Scanner-independent: the minimum is a share of the scan's beams (min_match_fraction) unless
		// an absolute min_match_points is given.
		const size_t min_match = min_match_fraction_ >= 0 ? static_cast<size_t>(min_match_fraction_ * n) : min_match_points_;
		if (icp_ && match_points_ > 0)
			// Pair about match_points_ scan points per ICP iteration, whatever the beam count.
			icp_->ICP_params.corresponding_points_decimation =
				static_cast<unsigned>(std::max<size_t>(1, n / static_cast<size_t>(match_points_)));
		// With min_far_range_cells > 0, scans that see nothing far (a 1.2 m clip) are not matched either:
		// in every scenario world matching them drifts 0.3-1.9 m in 60 s where odometry stays at 0.05-0.2.
		const bool sees_far =
			!(min_far_range_cells_ > 0) ||
			offload_nav::hit_range_quantile(ranges, n, rmin, rmax, offload_nav::kFarHitQuantile, rmax) >=
				min_far_range_cells_ * best_grid().getResolution();
		if (n_match < min_match || !sees_far)
		{
			// too few matchable hits (short scans in open space): dead-reckon on odometry, map anyway
			last_degenerate_ = true;
			std::fill(builder_valid.begin(), builder_valid.end(), 0);
		}
		else if (min_constraint_ > 0 && n_match > 0)
		{
			double lambda_min = 0, vx = 1, vy = 0;
			Normals nm;
			weakest_direction(ranges, hit, match, n, angle_min, angle_inc, lambda_min, vx, vy, nm);
			if (lambda_min < min_constraint_)
			{
				last_degenerate_ = true;
				// Direction across the weak one, in the robot frame (normals are in the laser frame).
				const double cl = std::cos(opts_.laser_yaw), sl = std::sin(opts_.laser_yaw);
				const double ux = -(sl * vx + cl * vy), uy = cl * vx - sl * vy;
				fed_incr = incr + constrained_match(prior, ux, uy, nm, match);
				std::fill(builder_valid.begin(), builder_valid.end(), 0);
			}
		}

		mrpt::obs::CActionRobotMovement2D act;
		act.estimationMethod = mrpt::obs::CActionRobotMovement2D::emOdometry;
		act.computeFromOdometry(fed_incr, motion_);
		act.timestamp = ts;
		mrpt::obs::CActionCollection acts;
		acts.insert(act);

		// --- the builder's scan: only hits it may match are valid (no fake points at range_max)
		const double inc_abs = std::abs(angle_inc);
		auto scan = CObservation2DRangeScan::Create();
		scan->sensorLabel = "LASER";
		scan->timestamp = ts;
		scan->resizeScan(n);
		scan->rightToLeft = angle_inc > 0;
		scan->aperture = static_cast<float>((n - 1) * inc_abs);
		scan->maxRange = rmax;
		scan->sensorPose = laser_pose3d(angle_min + 0.5 * (n - 1) * angle_inc);
		size_t n_rest = 0;
		for (size_t i = 0; i < n; ++i)
		{
			scan->setScanRange(i, hit[i] ? ranges[i] : rmax);
			scan->setScanRangeValidity(i, builder_valid[i]);
			n_rest += hit[i] && !builder_valid[i];
		}
		mrpt::obs::CSensoryFrame sf;
		sf.insert(scan);

		// --- run the builder
		bool inserted = false;
		if (icp_)
		{
			auto& keyframes = icp_private::keyframes(*icp_);
			const size_t before = keyframes.size();
			icp_->processActionObservation(acts, sf);
			inserted = keyframes.size() > before;
			keyframes.clear();	// see icp_private: never read back, they would grow without bound
			icp_private::path(*icp_).clear();
		}
		else
		{
			rbpf_->processActionObservation(acts, sf);
			inserted = rbpf_->m_statsLastIteration.observationsInserted;
		}

		// --- ICP: the builder put the hits it matched in its points map; add the other hits at the
		// pose it used, so the map gets the full scan.
		if (inserted && icp_ && n_rest)
		{
			CObservation2DRangeScan rest(*scan);
			for (size_t i = 0; i < n; ++i) rest.setScanRangeValidity(i, hit[i] && !builder_valid[i]);
			const CPose3D pose(icp_->getCurrentPoseEstimation()->getMeanVal());
			const CMultiMetricMap& mm = *icp_->getCurrentlyBuiltMetricMap();
			for (size_t k = 0;; ++k)
			{
				auto pm = mm.mapByClass<mrpt::maps::CPointsMap>(k);
				if (!pm) break;
				pm->insertObservation(rest, pose);
			}
		}

		// --- write the grid(s) with the same keyframe, at the pose(s) the builder inserted it: rays up
		// to where neighbouring beams are beam_gap_cells cells apart (no farther than range_max)
		if (inserted && (n_hits + n_clear) > 0)
		{
			const float rins = static_cast<float>(
				offload_nav::ScanGeometry::derive(angle_inc, rmax, best_grid().getResolution(), beam_gap_cells_)
					.insertion_range);
			CObservation2DRangeScan gscan(*scan);
			gscan.aperture = static_cast<float>(n * inc_abs);
			gscan.sensorPose = laser_pose3d(angle_min + 0.5 * n * angle_inc);
			for (size_t i = 0; i < n; ++i)
			{
				const bool clear = is_no_return(ranges[i], rmax);
				gscan.setScanRange(i, clear ? rins : gscan.getScanRange(i));
				gscan.setScanRangeValidity(i, hit[i] || clear);
			}
			if (icp_)
			{
				const CPose3D pose(icp_->getCurrentPoseEstimation()->getMeanVal());
				for (auto& g : grids_of(*icp_->getCurrentlyBuiltMetricMap()))
					insert_into_grid(*g, gscan, pose, rins);
			}
			else
			{
				auto& pdf = rbpf_->mapPDF;
				for (size_t i = 0; i < pdf.m_particles.size(); ++i)
				{
					// getLastPose() only ever writes false (empty path), so start from true.
					bool valid = true;
					const CPose3D pose(pdf.getLastPose(i, valid));
					if (!valid) continue;
					for (auto& g : grids_of(pdf.m_particles[i].d->mapTillNow))
						insert_into_grid(*g, gscan, pose, rins);
				}
			}
		}
		return finish_update(inserted, t0, stamp);
	}

	// Every processed scan's stamp and base pose: the graph back-end's at its optimised keyframes,
	// the others' as estimated online.
	std::vector<std::array<double, 4>> trajectory() const
	{
		std::lock_guard<std::mutex> lk(mtx_);
		if (graph_) return graph_->trajectory();
		return track_;
	}

	size_t n_loop_edges() const { return graph_ ? graph_->n_loop_edges() : 0; }

	std::array<double, 3> pose() const
	{
		std::lock_guard<std::mutex> lk(mtx_);
		return current_pose();
	}

   private:
	bool finish_update(bool inserted, std::chrono::steady_clock::time_point t0, double stamp)
	{
		n_keyframes_ += inserted;
		++n_updates_;
		last_inserted_ = inserted;
		if (!graph_)
		{
			const auto p = current_pose();
			track_.push_back({stamp, p[0], p[1], p[2]});
		}
		last_update_ms_ =
			std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
		return inserted;
	}

	std::array<double, 3> current_pose() const
	{
		if (graph_)
		{
			const auto p = graph_->pose();
			return {p.x(), p.y(), p.phi()};
		}
		if (icp_)
		{
			const CPose3D p = icp_->getCurrentPoseEstimation()->getMeanVal();
			return {p.x(), p.y(), p.yaw()};
		}
		// Most likely particle (its map is the one exported), including odometry since the last PF step.
		const auto pdf = rbpf_->getCurrentPoseEstimation();
		const auto* parts = dynamic_cast<const mrpt::poses::CPose3DPDFParticles*>(pdf.get());
		if (!parts) throw std::runtime_error("unexpected RBPF pose PDF type");
		const auto p = parts->getMostLikelyParticle();
		return {p.x, p.y, p.yaw};
	}

   public:
	struct GridSnapshot
	{
		std::vector<float> prob;
		std::vector<uint8_t> known;
		float resolution = 0, x_min = 0, y_min = 0;
		unsigned width = 0, height = 0;
	};

	// Copies the current best grid (row-major, rows = y from y_min, cols = x from x_min).
	GridSnapshot snapshot(bool with_data) const
	{
		std::lock_guard<std::mutex> lk(mtx_);
		const COccupancyGridMap2D& g = best_grid();
		GridSnapshot s;
		s.resolution = g.getResolution();
		s.x_min = g.getXMin();
		s.y_min = g.getYMin();
		s.width = g.getSizeX();
		s.height = g.getSizeY();
		if (!with_data) return s;
		const auto& raw = g.getRawMap();
		const size_t nc = size_t(s.width) * s.height;
		if (raw.size() < nc) throw std::runtime_error("grid raw map smaller than its size");
		s.prob.resize(nc);
		s.known.resize(nc);
		using cell_t = COccupancyGridMap2D::cellType;
		if constexpr (sizeof(cell_t) == 1)
		{
			static const OccLut lut;
			for (size_t i = 0; i < nc; ++i)
			{
				const auto c = raw[i];
				s.prob[i] = lut.p[static_cast<uint8_t>(c)];
				s.known[i] = c != 0;
			}
		}
		else
		{
			for (size_t i = 0; i < nc; ++i)
			{
				s.prob[i] = occupancy_of(raw[i]);
				s.known[i] = raw[i] != 0;
			}
		}
		return s;
	}

	struct Entropy
	{
		double H = 0, I = 0, mean_H = 0, mean_I = 0, mapped_area = 0;
		size_t mapped_cells = 0, cells = 0;
	};

	// Grid entropy in bits: a cell with occupancy p contributes h(p) = -p log2 p - (1-p) log2 (1-p)
	// (1 bit when unknown). Not COccupancyGridMap2D::computeEntropy(): in MRPT 2.5 its table forces
	// h = 0 for cell value 0, which is the *unknown* log-odds cell, so an empty grid reports H = 0 and
	// every cell "mapped".
	Entropy entropy() const
	{
		std::lock_guard<std::mutex> lk(mtx_);
		const COccupancyGridMap2D& g = best_grid();
		const auto& raw = g.getRawMap();
		const size_t nc = size_t(g.getSizeX()) * g.getSizeY();
		static const std::array<double, 256> hlut = [] {
			std::array<double, 256> t{};
			for (int v = -128; v < 128; ++v)
			{
				const double p = occupancy_of(static_cast<COccupancyGridMap2D::cellType>(v));
				t[static_cast<uint8_t>(static_cast<int8_t>(v))] =
					(p <= 0 || p >= 1) ? 0.0 : -(p * std::log2(p) + (1 - p) * std::log2(1 - p));
			}
			return t;
		}();
		Entropy e;
		e.cells = nc;
		for (size_t i = 0; i < nc && i < raw.size(); ++i)
		{
			const auto c = raw[i];
			double h;
			if constexpr (sizeof(c) == 1) h = hlut[static_cast<uint8_t>(c)];
			else
			{
				const double p = occupancy_of(c);
				h = (p <= 0 || p >= 1) ? 0.0 : -(p * std::log2(p) + (1 - p) * std::log2(1 - p));
			}
			e.H += h;
			e.mapped_cells += (c != 0);
		}
		e.I = double(nc) - e.H;
		if (nc)
		{
			e.mean_H = e.H / nc;
			e.mean_I = e.I / nc;
		}
		e.mapped_area = e.mapped_cells * double(g.getResolution()) * g.getResolution();
		return e;
	}

	const SlamCoreOptions& options() const { return opts_; }
	double last_update_ms() const { return last_update_ms_; }
	size_t n_updates() const { return n_updates_; }
	size_t n_keyframes() const { return n_keyframes_; }
	bool last_inserted() const { return last_inserted_; }
	bool last_degenerate() const { return last_degenerate_; }
	std::string method() const { return opts_.method; }

   private:
	static bool is_no_return(float r, float rmax) { return offload_nav::is_no_return(r, rmax); }

	static CPose2D to_pose2d(const std::array<double, 3>& p) { return CPose2D(p[0], p[1], p[2]); }

	// Laser pose on the robot with its x axis rotated by yaw_in_laser (MRPT scans are symmetric about
	// the sensor's x axis, so the scan centre goes into the sensor yaw).
	CPose3D laser_pose3d(double yaw_in_laser) const
	{
		return CPose3D(opts_.laser_x, opts_.laser_y, opts_.laser_z, opts_.laser_yaw + yaw_in_laser, 0, 0);
	}

	// Clears match[i] for hits that, seen from the robot pose `robot`, have no occupied cell of the
	// current best grid within overlap_radius_.
	void overlap_filter(const CPose2D& robot, const float* ranges, size_t n, double angle_min,
						double angle_inc, std::vector<uint8_t>& match) const
	{
		const COccupancyGridMap2D& g = best_grid();
		const auto& raw = g.getRawMap();
		const int sx = static_cast<int>(g.getSizeX()), sy = static_cast<int>(g.getSizeY());
		const CPose2D laser = robot + CPose2D(opts_.laser_x, opts_.laser_y, opts_.laser_yaw);
		const int k = std::max(1, static_cast<int>(std::ceil(overlap_radius_ / g.getResolution())));
		const double c0 = std::cos(laser.phi()), s0 = std::sin(laser.phi());
		for (size_t i = 0; i < n; ++i)
		{
			if (!match[i]) continue;
			const double a = angle_min + i * angle_inc, r = ranges[i];
			const double lx = r * std::cos(a), ly = r * std::sin(a);
			const int cx = g.x2idx(laser.x() + c0 * lx - s0 * ly);
			const int cy = g.y2idx(laser.y() + s0 * lx + c0 * ly);
			bool near = false;
			for (int y = std::max(0, cy - k); !near && y <= std::min(sy - 1, cy + k); ++y)
				for (int x = std::max(0, cx - k); x <= std::min(sx - 1, cx + k); ++x)
					if (raw[size_t(y) * sx + x] < 0)  // log-odds of FREE < 0: more likely occupied
					{
						near = true;
						break;
					}
			match[i] = near;
		}
	}

	// Weakest translational direction (unit (vx, vy), laser frame) of the matched hits, and how much
	// they constrain it: lambda_min of sum(n n^T) over their local line normals, i.e. roughly "how many
	// points" face that direction. Normals come from a line fit over +-4 neighbouring beams.
	struct Normals
	{
		std::vector<double> px, py, nx, ny;	 // hit points and their unit normals, laser frame
		std::vector<uint8_t> ok;  // normal available (point on a locally straight surface)
	};

	static void weakest_direction(const float* ranges, const std::vector<uint8_t>& hit,
								  const std::vector<uint8_t>& match, size_t n, double angle_min,
								  double angle_inc, double& lambda_min, double& vx, double& vy, Normals& out)
	{
		constexpr int kHalf = 4;
		const bool full_turn = n * std::abs(angle_inc) > kTwoPi - 1.5 * std::abs(angle_inc);
		out.px.assign(n, 0);
		out.py.assign(n, 0);
		out.nx.assign(n, 0);
		out.ny.assign(n, 0);
		out.ok.assign(n, 0);
		auto& px = out.px;
		auto& py = out.py;
		for (size_t i = 0; i < n; ++i)
			if (hit[i])
			{
				const double a = angle_min + i * angle_inc;
				px[i] = ranges[i] * std::cos(a);
				py[i] = ranges[i] * std::sin(a);
			}
		double A = 0, B = 0, C = 0;	 // sum of n n^T = [[A, B], [B, C]]
		const long N = static_cast<long>(n);
		for (long i = 0; i < N; ++i)
		{
			if (!match[i]) continue;
			double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
			int m = 0;
			for (long k = -kHalf; k <= kHalf; ++k)
			{
				long j = i + k;
				if (full_turn) j = (j + N) % N;
				else if (j < 0 || j >= N)
					continue;
				if (!hit[j]) continue;
				// Same surface only: neighbours no farther than ~15 cm per beam step.
				if (std::hypot(px[j] - px[i], py[j] - py[i]) > 0.15 * (std::abs(k) + 1)) continue;
				sx += px[j], sy += py[j], sxx += px[j] * px[j], sxy += px[j] * py[j], syy += py[j] * py[j];
				++m;
			}
			if (m < kHalf + 1) continue;
			const double mx = sx / m, my = sy / m;
			const double cxx = sxx / m - mx * mx, cxy = sxy / m - mx * my, cyy = syy / m - my * my;
			const double tr = 0.5 * (cxx + cyy), det = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
			const double l0 = tr - det, l1 = tr + det;
			if (!(l1 > 0) || l0 > 0.05 * l1) continue;	// not a line (corner, clutter, noise)
			// Normal = eigenvector of the smallest eigenvalue.
			double nx = cxy, ny = l0 - cxx;
			if (std::abs(cxy) < 1e-12) nx = (cxx < cyy) ? 1 : 0, ny = (cxx < cyy) ? 0 : 1;
			const double nn = std::hypot(nx, ny);
			if (!(nn > 0)) continue;
			nx /= nn, ny /= nn;
			out.nx[i] = nx, out.ny[i] = ny, out.ok[i] = 1;
			A += nx * nx, B += nx * ny, C += ny * ny;
		}
		const double tr = 0.5 * (A + C), det = std::sqrt(0.25 * (A - C) * (A - C) + B * B);
		lambda_min = tr - det;
		if (std::abs(B) > 1e-12) vx = lambda_min - C, vy = B;
		else vx = (A < C) ? 1 : 0, vy = (A < C) ? 0 : 1;
		const double vn = std::hypot(vx, vy);
		if (vn > 0) vx /= vn, vy /= vn;
	}

	// Point-to-line alignment of the matched hits to the occupied cells of the best grid, solving only
	// for the heading and the translation across (ux, uy) (robot frame); the translation along the
	// weak direction stays at the prior. Point-to-line residuals cost nothing for sliding along a
	// wall, so unlike point-to-point ICP they are not biased by how the scan samples the walls.
	// Returns the correction prior^-1 (+) result (robot frame), identity if too few points match.
	CPose2D constrained_match(const CPose2D& prior, double ux, double uy, const Normals& nm,
							  const std::vector<uint8_t>& match) const
	{
		const COccupancyGridMap2D& g = best_grid();
		const auto& raw = g.getRawMap();
		const int sx = static_cast<int>(g.getSizeX()), sy = static_cast<int>(g.getSizeY());
		const double res = g.getResolution(), x0 = g.getXMin(), y0 = g.getYMin();
		// ICP back-end: exact map points (KD-tree); RBPF: occupied cell centres of the best grid.
		mrpt::maps::CPointsMap::Ptr ref_pts;
		if (icp_) ref_pts = icp_->getCurrentlyBuiltMetricMap()->mapByClass<mrpt::maps::CPointsMap>();
		if (ref_pts && ref_pts->empty()) return CPose2D();
		// Points and normals in the robot frame.
		const double cl = std::cos(opts_.laser_yaw), sl = std::sin(opts_.laser_yaw);
		std::vector<std::array<double, 4>> pts;	 // x, y, nx, ny
		for (size_t i = 0; i < match.size(); ++i)
			if (match[i] && nm.ok[i])
				pts.push_back({opts_.laser_x + cl * nm.px[i] - sl * nm.py[i],
							   opts_.laser_y + sl * nm.px[i] + cl * nm.py[i], cl * nm.nx[i] - sl * nm.ny[i],
							   sl * nm.nx[i] + cl * nm.ny[i]});
		if (pts.size() < 10) return CPose2D();

		double s = 0, phi = 0;	// unknowns: shift along u (robot frame at the prior), heading change
		const double ux_m = std::cos(prior.phi()) * ux - std::sin(prior.phi()) * uy;
		const double uy_m = std::sin(prior.phi()) * ux + std::cos(prior.phi()) * uy;
		double thr = std::max(overlap_radius_, 2 * res);
		size_t used = 0;
		for (int it = 0; it < 30; ++it)
		{
			const double th = prior.phi() + phi, c = std::cos(th), sn = std::sin(th);
			const double tx = prior.x() + s * ux_m, ty = prior.y() + s * uy_m;
			const int k = static_cast<int>(std::ceil(thr / res));
			double H00 = 0, H01 = 0, H11 = 0, b0 = 0, b1 = 0;
			used = 0;
			for (const auto& p : pts)
			{
				const double wx = tx + c * p[0] - sn * p[1], wy = ty + sn * p[0] + c * p[1];
				double best = thr * thr, qx = 0, qy = 0;
				if (ref_pts)
				{
					float fx, fy, d2;
					ref_pts->kdTreeClosestPoint2D(static_cast<float>(wx), static_cast<float>(wy), fx, fy, d2);
					if (d2 < best) best = d2, qx = fx, qy = fy;
				}
				else
				{
					const int cx = g.x2idx(wx), cy = g.y2idx(wy);
					for (int y = std::max(0, cy - k); y <= std::min(sy - 1, cy + k); ++y)
						for (int x = std::max(0, cx - k); x <= std::min(sx - 1, cx + k); ++x)
							if (raw[size_t(y) * sx + x] < 0)
							{
								const double ex = x0 + (x + 0.5) * res - wx, ey = y0 + (y + 0.5) * res - wy;
								const double d2 = ex * ex + ey * ey;
								if (d2 < best) best = d2, qx = wx + ex, qy = wy + ey;
							}
					if (best < thr * thr)
					{
						// Sub-cell target: centroid of the occupied cells around the nearest one, which
						// follows a wall better than a single cell centre of its staircase.
						const int bx = g.x2idx(qx), by = g.y2idx(qy);
						double mx = 0, my = 0;
						int m = 0;
						for (int y = std::max(0, by - 1); y <= std::min(sy - 1, by + 1); ++y)
							for (int x = std::max(0, bx - 1); x <= std::min(sx - 1, bx + 1); ++x)
								if (raw[size_t(y) * sx + x] < 0)
									mx += x0 + (x + 0.5) * res, my += y0 + (y + 0.5) * res, ++m;
						qx = mx / m, qy = my / m;
					}
				}
				if (best >= thr * thr) continue;
				const double nx = c * p[2] - sn * p[3], ny = sn * p[2] + c * p[3];	// map-frame normal
				const double r = nx * (wx - qx) + ny * (wy - qy);
				const double j0 = nx * ux_m + ny * uy_m;
				const double j1 = nx * (-sn * p[0] - c * p[1]) + ny * (c * p[0] - sn * p[1]);
				H00 += j0 * j0, H01 += j0 * j1, H11 += j1 * j1, b0 += j0 * r, b1 += j1 * r;
				++used;
			}
			if (used < 10) return CPose2D();
			const double det = H00 * H11 - H01 * H01;
			if (!(std::abs(det) > 1e-9)) return CPose2D();
			const double ds = -(H11 * b0 - H01 * b1) / det, dphi = -(H00 * b1 - H01 * b0) / det;
			s += ds, phi += dphi;
			if (std::abs(s) > 0.5 || std::abs(phi) > 0.3) return CPose2D();  // diverged: keep odometry
			if (std::abs(ds) < 1e-4 && std::abs(dphi) < 1e-5)
			{
				if (thr <= 2 * res + 1e-9) break;
				thr = std::max(2 * res, 0.5 * thr);	 // coarse to fine
			}
		}
		if (used < 0.5 * pts.size()) return CPose2D();
		const CPose2D result(prior.x() + s * ux_m, prior.y() + s * uy_m, prior.phi() + phi);
		return result - prior;
	}

	void load_motion_model()
	{
		// Gaussian odometry model of CActionRobotMovement2D (used by the RBPF for sampling; the ICP
		// builder only uses the mean increment). Units: a1 m/m, a2 m/rad, a3 rad/m, a4 rad/rad.
		auto& g = motion_.gaussianModel;
		const auto& s = opts_.motion_section;
		motion_.modelSelection = mrpt::obs::CActionRobotMovement2D::mmGaussian;
		g.a1 = cfg_.read_double(s, "a1", g.a1);
		g.a2 = cfg_.read_double(s, "a2", g.a2);
		g.a3 = cfg_.read_double(s, "a3", g.a3);
		g.a4 = cfg_.read_double(s, "a4", g.a4);
		g.minStdXY = cfg_.read_double(s, "minStdXY", g.minStdXY);
		g.minStdPHI = mrpt::DEG2RAD(cfg_.read_double(s, "minStdPHI_deg", mrpt::RAD2DEG(g.minStdPHI)));
		// offload_nav's own keys, in the builder section (see process()).
		overlap_radius_ = cfg_.read_double(opts_.section, "overlap_radius", 0.15);
		min_constraint_ = cfg_.read_double(opts_.section, "min_constraint", 8.0);
		min_match_points_ = static_cast<size_t>(cfg_.read_int(opts_.section, "min_match_points", 0));
		min_match_fraction_ = cfg_.read_double(opts_.section, "min_match_fraction", -1.0);
		match_points_ = cfg_.read_int(opts_.icp_section, "match_points", 0);
		beam_gap_cells_ = cfg_.read_double(opts_.section, "beam_gap_cells", 4.0);
		min_far_range_cells_ = cfg_.read_double(opts_.section, "min_far_range_cells", 0.0);
	}

	// The graph back-end's options: keys of the builder section, defaults of GraphSlamOptions.
	offload_nav::GraphSlamOptions graph_options() const
	{
		offload_nav::GraphSlamOptions g;
		const auto& s = opts_.section;
		g.resolution = opts_.resolution > 0 ? opts_.resolution : cfg_.read_double(s, "resolution", g.resolution);
		g.keyframe_distance = cfg_.read_double(s, "keyframe_distance", g.keyframe_distance);
		g.keyframe_angle_deg = cfg_.read_double(s, "keyframe_angle_deg", g.keyframe_angle_deg);
		g.keyframe_range_fraction = cfg_.read_double(s, "keyframe_range_fraction", g.keyframe_range_fraction);
		g.local_map_reach = cfg_.read_double(s, "local_map_reach", g.local_map_reach);
		g.local_map_max_keyframes = cfg_.read_int(s, "local_map_max_keyframes", g.local_map_max_keyframes);
		g.beam_gap_cells = cfg_.read_double(s, "beam_gap_cells", g.beam_gap_cells);
		g.min_hit_fraction = cfg_.read_double(s, "min_hit_fraction", g.min_hit_fraction);
		g.min_far_range_cells = cfg_.read_double(s, "min_far_range_cells", g.min_far_range_cells);
		g.min_goodness = cfg_.read_double(s, "min_goodness", g.min_goodness);
		g.loop_radius = cfg_.read_double(s, "loop_radius", g.loop_radius);
		g.loop_radius_growth = cfg_.read_double(s, "loop_radius_growth", g.loop_radius_growth);
		g.loop_radius_max = cfg_.read_double(s, "loop_radius_max", g.loop_radius_max);
		g.loop_min_path = cfg_.read_double(s, "loop_min_path", g.loop_min_path);
		g.loop_submap_reach = cfg_.read_double(s, "loop_submap_reach", g.loop_submap_reach);
		g.loop_min_goodness = cfg_.read_double(s, "loop_min_goodness", g.loop_min_goodness);
		g.loop_window = cfg_.read_double(s, "loop_window", g.loop_window);
		g.loop_window_max = cfg_.read_double(s, "loop_window_max", g.loop_window_max);
		g.loop_window_phi_deg = cfg_.read_double(s, "loop_window_phi_deg", g.loop_window_phi_deg);
		g.loop_min_score = cfg_.read_double(s, "loop_min_score", g.loop_min_score);
		g.loop_ambiguity = cfg_.read_double(s, "loop_ambiguity", g.loop_ambiguity);
		g.loop_confirmations = cfg_.read_int(s, "loop_confirmations", g.loop_confirmations);
		g.loop_confirm_path = cfg_.read_double(s, "loop_confirm_path", g.loop_confirm_path);
		g.loop_candidates = cfg_.read_int(s, "loop_candidates", g.loop_candidates);
		g.loop_outlier_trans = cfg_.read_double(s, "loop_outlier_trans", g.loop_outlier_trans);
		g.loop_outlier_rot_deg = cfg_.read_double(s, "loop_outlier_rot_deg", g.loop_outlier_rot_deg);
		g.edge_std_xy = cfg_.read_double(s, "edge_std_xy", g.edge_std_xy);
		g.odom_std_factor = cfg_.read_double(s, "odom_std_factor", g.odom_std_factor);
		g.optimizer_iterations = cfg_.read_int(s, "optimizer_iterations", g.optimizer_iterations);
		g.optimize_every = cfg_.read_int(s, "optimize_every", g.optimize_every);
		g.loop_max_weak_std = cfg_.read_double(s, "loop_max_weak_std", g.loop_max_weak_std);
		g.loop_max_conflict = cfg_.read_double(s, "loop_max_conflict", g.loop_max_conflict);
		g.laser_x = opts_.laser_x;
		g.laser_y = opts_.laser_y;
		g.laser_yaw = opts_.laser_yaw;
		return g;
	}

	// Applies our overrides and the grid ownership rules to every occupancy-grid definition.
	void patch_initializers(TSetOfMetricMapInitializers& inits) const
	{
		size_t n_grids = 0;
		for (auto& ini : inits)
		{
			auto* def = dynamic_cast<COccupancyGridMap2D::TMapDefinition*>(ini.get());
			if (!def) continue;
			++n_grids;
			if (opts_.resolution > 0) def->resolution = static_cast<float>(opts_.resolution);
			if (opts_.map_size > 0)
			{
				const float h = static_cast<float>(0.5 * opts_.map_size);
				def->min_x = def->min_y = -h;
				def->max_x = def->max_y = h;
			}
			// See the header comment: the grids are written by insert_into_grid() only.
			def->genericMapParams.enableObservationInsertion = false;
			def->insertionOpts.considerInvalidRangesAsFreeSpace = false;
		}
		if (!n_grids)
			throw std::invalid_argument(
				"the ini defines no occupancy grid (set occupancyGrid_count=1 in [" + opts_.section + "])");
	}

	// x0: the initial pose (nullptr: the origin).
	void build(const CPose2D* x0 = nullptr)
	{
		std::unique_ptr<mrpt::poses::CPosePDFGaussian> pdf0;
		if (x0) pdf0 = std::make_unique<mrpt::poses::CPosePDFGaussian>(*x0);
		// Destroy the previous builder (and every map, keyframe and particle it owns) before making the
		// next, so peak memory does not double on reset.
		icp_.reset();
		rbpf_.reset();
		graph_.reset();
		track_.clear();
		if (opts_.seed >= 0)
			mrpt::random::getRandomGenerator().randomize(static_cast<uint32_t>(opts_.seed));
		if (opts_.method == "graph")
		{
			graph_ = std::make_unique<offload_nav::PoseGraphSlam>(graph_options());
			if (x0) graph_->set_origin(*x0);
		}
		else if (opts_.method == "icp")
		{
			auto b = std::make_unique<mrpt::slam::CMetricMapBuilderICP>();
			b->ICP_options.loadFromConfigFile(cfg_, opts_.section);
			b->ICP_params.loadFromConfigFile(cfg_, opts_.icp_section);
			patch_initializers(b->ICP_options.mapInitializers);
			b->initialize(mrpt::maps::CSimpleMap(), pdf0.get());
			b->options.enableMapUpdating = true;
			icp_ = std::move(b);
		}
		else
		{
			mrpt::slam::CMetricMapBuilderRBPF::TConstructionOptions o;
			o.loadFromConfigFile(cfg_, opts_.section);
			if (opts_.particles > 0) o.PF_options.sampleSize = static_cast<unsigned>(opts_.particles);
			patch_initializers(o.mapsInitializers);
			auto b = std::make_unique<mrpt::slam::CMetricMapBuilderRBPF>(o);
			// The particle filter logs through mapPDF's own logger ("PF_implementation"), which the
			// builder does not configure: give it the ini's verbosity too.
			b->mapPDF.setMinLoggingLevel(o.verbosity_level);
			b->initialize(mrpt::maps::CSimpleMap(), pdf0.get());
			b->options.enableMapUpdating = true;
			rbpf_ = std::move(b);
		}
		have_prev_odo_ = have_prev_stamp_ = false;
		n_updates_ = n_keyframes_ = 0;
		last_update_ms_ = 0;
		last_inserted_ = false;
	}

	void insert_into_grid(COccupancyGridMap2D& g, const CObservation2DRangeScan& gscan, const CPose3D& pose,
						  float rmax)
	{
		// Clipped rays end at range_max: with maxDistanceInsertion <= range_max MRPT clears them up to it
		// and marks no end cell. Restore everything afterwards (the builder reads these options too).
		auto& io = g.insertionOptions;
		const float saved_max = io.maxDistanceInsertion;
		io.maxDistanceInsertion = std::min(saved_max, rmax);
		io.considerInvalidRangesAsFreeSpace = false;
		g.genericMapParams.enableObservationInsertion = true;
		try
		{
			g.insertObservation(gscan, pose);
		}
		catch (...)
		{
			g.genericMapParams.enableObservationInsertion = false;
			io.maxDistanceInsertion = saved_max;
			throw;
		}
		g.genericMapParams.enableObservationInsertion = false;
		io.maxDistanceInsertion = saved_max;
	}

	const COccupancyGridMap2D& best_grid() const
	{
		if (graph_) return graph_->grid();
		const CMultiMetricMap* mm =
			icp_ ? icp_->getCurrentlyBuiltMetricMap() : rbpf_->getCurrentlyBuiltMetricMap();
		auto g = mm ? mm->mapByClass<COccupancyGridMap2D>() : COccupancyGridMap2D::Ptr();
		if (!g) throw std::runtime_error("the SLAM map has no occupancy grid");
		return *g;
	}

	SlamCoreOptions opts_;
	mrpt::config::CConfigFileMemory cfg_;
	mrpt::obs::CActionRobotMovement2D::TMotionModelOptions motion_;
	std::unique_ptr<mrpt::slam::CMetricMapBuilderICP> icp_;
	std::unique_ptr<mrpt::slam::CMetricMapBuilderRBPF> rbpf_;
	std::unique_ptr<offload_nav::PoseGraphSlam> graph_;
	std::vector<std::array<double, 4>> track_;	// icp / rbpf: (stamp, x, y, yaw) of every scan
	mutable std::mutex mtx_;

	CPose2D prev_odo_;
	bool have_prev_odo_ = false;
	double prev_stamp_ = 0;
	double stamp_offset_ = 0;
	bool have_prev_stamp_ = false;
	size_t n_updates_ = 0, n_keyframes_ = 0;
	double last_update_ms_ = 0;
	bool last_inserted_ = false;
	double overlap_radius_ = 0.15;
	double min_constraint_ = 8.0;
	size_t min_match_points_ = 0;
	double min_match_fraction_ = -1;  // < 0: min_match_points
	int match_points_ = 0;			  // > 0: ICP decimation derived from the beam count
	double beam_gap_cells_ = 4;
	double min_far_range_cells_ = 0;  // scans whose far hits are nearer are not matched (0: off)
	bool last_degenerate_ = false;
};

// ------------------------------------------------------------------------------------------------
// Python bindings
// ------------------------------------------------------------------------------------------------
namespace
{
void check_finite(double v, const char* name)
{
	if (!std::isfinite(v)) throw py::value_error(std::string(name) + " must be finite, got " + std::to_string(v));
}

// Hands a buffer to numpy without a copy; the capsule frees it with the array. Out is the numpy
// element type (bool is filled from 0/1 bytes). Only array_t with explicit strides is used: pybind11
// 2.10 predates NumPy 2, whose dtype struct layout changed, and this path never reads descr->elsize.
template <typename Out, typename T>
py::array_t<Out> to_numpy_2d(std::vector<T>&& v, size_t h, size_t w)
{
	static_assert(sizeof(Out) == sizeof(T), "element size mismatch");
	auto* heap = new std::vector<T>(std::move(v));
	py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
	return py::array_t<Out>(
		{static_cast<py::ssize_t>(h), static_cast<py::ssize_t>(w)},
		{static_cast<py::ssize_t>(w * sizeof(T)), static_cast<py::ssize_t>(sizeof(T))},
		reinterpret_cast<const Out*>(heap->data()), owner);
}

py::dict grid_dict(const GridSlam& s)
{
	GridSlam::GridSnapshot snap;
	{
		py::gil_scoped_release nogil;
		snap = s.snapshot(true);
	}
	py::dict d;
	d["probability"] = to_numpy_2d<float>(std::move(snap.prob), snap.height, snap.width);
	d["known"] = to_numpy_2d<bool>(std::move(snap.known), snap.height, snap.width);
	d["resolution"] = snap.resolution;
	d["x_min"] = snap.x_min;
	d["y_min"] = snap.y_min;
	d["width"] = snap.width;
	d["height"] = snap.height;
	return d;
}
}  // namespace

PYBIND11_MODULE(_slam_core, m)
{
	m.doc() =
		"2D grid SLAM over MRPT (CMetricMapBuilderICP or CMetricMapBuilderRBPF), for offload_nav.\n"
		"Use offload_nav.slam.grid_slam (the Python facade) rather than this module directly.";
	m.attr("MRPT_VERSION") = py::str(MRPT_version_str);
	// pybind11 < 2.12 looks numpy's C API up in a function-local static on first use, importing numpy
	// inside it: two threads whose first process() calls meet (cloud_slam's clients) deadlock on the
	// static's guard and the GIL. Done here, at import, it happens once under the import lock.
	py::detail::npy_api::get();

	py::class_<GridSlam>(m, "GridSlam", R"doc(
MRPT grid SLAM fed with laser scans and wheel odometry.

Frames: with origin_at_odom (the default) the map frame starts equal to the odometry frame: the pose
of the FIRST scan after construction or reset() is its odometry pose, so instances started at
different times (robot and cloud SLAM) share one map frame. Otherwise that first pose is the origin.
pose is the base (not laser) pose in the map frame.
Odometry is used as the motion prior (ICP starts from it; the RBPF samples from it).

Grid: occupancy probability (not MRPT's freeness), float32, row-major with rows along y from y_min and
columns along x from x_min (nav_msgs/OccupancyGrid order); unknown cells are exactly 0.5 and known is
False. The grid grows as the robot explores; exports give its current extent.
)doc")
		.def(
			py::init([](const std::string& method, const std::string& ini_path, const std::string& section,
						const std::string& icp_section, const std::string& motion_section, double resolution,
						double map_size, int particles, double laser_x, double laser_y, double laser_z,
						double laser_yaw, long seed, bool origin_at_odom) {
				SlamCoreOptions o;
				o.method = method;
				o.ini_path = ini_path;
				o.section = section;
				o.icp_section = icp_section;
				o.motion_section = motion_section;
				o.resolution = resolution;
				o.map_size = map_size;
				o.particles = particles;
				o.laser_x = laser_x;
				o.laser_y = laser_y;
				o.laser_z = laser_z;
				o.laser_yaw = laser_yaw;
				o.seed = seed;
				o.origin_at_odom = origin_at_odom;
				return std::make_unique<GridSlam>(std::move(o));
			}),
			py::arg("method"), py::arg("ini_path"), py::arg("section") = "MappingApplication",
			py::arg("icp_section") = "ICP", py::arg("motion_section") = "MotionModel",
			py::arg("resolution") = 0.0, py::arg("map_size") = 0.0, py::arg("particles") = 0,
			py::arg("laser_x") = 0.0, py::arg("laser_y") = 0.0, py::arg("laser_z") = 0.0,
			py::arg("laser_yaw") = 0.0, py::arg("seed") = 0, py::arg("origin_at_odom") = true,
			R"doc(method: "icp", "rbpf" or "graph". ini_path: MRPT .ini (read once). section: builder/maps section;
icp_section: CICP options (icp only); motion_section: odometry noise model. resolution, map_size (m,
initial square extent), particles (rbpf): overrides when > 0. laser_*: laser pose in the base frame.
seed >= 0 reseeds MRPT's global random generator at construction and on every reset().
origin_at_odom: see the class doc (frames).)doc")
		.def(
			"process",
			[](GridSlam& s, py::array_t<float, py::array::c_style | py::array::forcecast> ranges,
			   double angle_min, double angle_increment, double range_min, double range_max, double odom_x,
			   double odom_y, double odom_yaw, double stamp_seconds, double angle_max) {
				if (ranges.ndim() != 1)
					throw py::value_error("ranges must be a 1-D array, got ndim=" + std::to_string(ranges.ndim()));
				const size_t n = static_cast<size_t>(ranges.shape(0));
				if (n < 2) throw py::value_error("ranges needs at least 2 beams, got " + std::to_string(n));
				check_finite(angle_min, "angle_min");
				check_finite(angle_increment, "angle_increment");
				if (angle_increment == 0) throw py::value_error("angle_increment must be non-zero");
				check_finite(range_min, "range_min");
				check_finite(range_max, "range_max");
				if (range_min < 0) throw py::value_error("range_min must be >= 0");
				if (!(range_max > range_min))
					throw py::value_error(
						"range_max (" + std::to_string(range_max) + ") must be > range_min (" +
						std::to_string(range_min) + ")");
				for (double v : {odom_x, odom_y, odom_yaw}) check_finite(v, "odometry");
				check_finite(stamp_seconds, "stamp_seconds");
				if (n * std::abs(angle_increment) > kTwoPi * (1 + 1e-4))
					throw py::value_error(
						"ranges length mismatch: " + std::to_string(n) + " beams x |angle_increment| " +
						std::to_string(std::abs(angle_increment)) + " rad exceeds a full turn");
				if (!std::isnan(angle_max))
				{
					check_finite(angle_max, "angle_max");
					const double expected = std::round((angle_max - angle_min) / angle_increment) + 1;
					if (expected != static_cast<double>(n))
						throw py::value_error(
							"ranges length mismatch: got " + std::to_string(n) +
							" beams, angle_min/angle_max/angle_increment imply " +
							std::to_string(static_cast<long>(expected)));
				}
				const float* data = ranges.data();
				py::gil_scoped_release nogil;  // ranges stays alive: the caster holds a reference
				return s.process(
					data, n, angle_min, angle_increment, range_min, range_max, odom_x, odom_y, odom_yaw,
					stamp_seconds);
			},
			py::arg("ranges"), py::arg("angle_min"), py::arg("angle_increment"), py::arg("range_min"),
			py::arg("range_max"), py::arg("odom_x"), py::arg("odom_y"), py::arg("odom_yaw"),
			py::arg("stamp_seconds"), py::arg("angle_max") = std::numeric_limits<double>::quiet_NaN(),
			R"doc(Feeds one scan (beam i at angle_min + i*angle_increment in the laser frame) and the
odometry pose (any fixed odom frame; only increments are used) at its time. A beam is a hit if finite
and in [range_min, range_max); +inf or >= range_max means no return within range_max and clears free
space up to range_max; NaN, -inf and < range_min are ignored. angle_max, if given, must agree with the
number of beams. Returns True when the scan became a map keyframe. Raises ValueError on bad input.)doc")
		.def(
			"reset",
			[](GridSlam& s) {
				py::gil_scoped_release nogil;
				s.reset();
			},
			"Forgets map, keyframes, particles and pose (all freed); the next scan starts a new map (frames: see the class doc).")
		.def_property_readonly(
			"pose",
			[](const GridSlam& s) {
				py::gil_scoped_release nogil;
				return s.pose();
			},
			"(x, y, yaw) of the robot base in the map frame.")
		.def("grid", &grid_dict,
			 "Snapshot dict: probability (float32 HxW), known (bool HxW), resolution, x_min, y_min, width, height.")
		.def(
			"occupancy",
			[](const GridSlam& s) {
				GridSlam::GridSnapshot snap;
				{
					py::gil_scoped_release nogil;
					snap = s.snapshot(true);
				}
				return to_numpy_2d<float>(std::move(snap.prob), snap.height, snap.width);
			},
			"Occupancy probability, float32 HxW (rows = y); unknown cells are exactly 0.5.")
		.def(
			"grid_geometry",
			[](const GridSlam& s) {
				GridSlam::GridSnapshot snap;
				{
					py::gil_scoped_release nogil;
					snap = s.snapshot(false);
				}
				return py::make_tuple(snap.resolution, snap.x_min, snap.y_min, snap.width, snap.height);
			},
			"(resolution, x_min, y_min, width, height) of the current grid.")
		.def(
			"entropy",
			[](const GridSlam& s) {
				GridSlam::Entropy e;
				{
					py::gil_scoped_release nogil;
					e = s.entropy();
				}
				py::dict d;
				d["H"] = e.H;
				d["I"] = e.I;
				d["mean_H"] = e.mean_H;
				d["mean_I"] = e.mean_I;
				d["mapped_cells"] = e.mapped_cells;
				d["mapped_area"] = e.mapped_area;
				d["cells"] = e.cells;
				return d;
			},
			"Entropy of the current grid in bits: H = sum of cell entropies (an unknown cell is 1 bit, so H "
			"grows with the grid extent), I = cells - H, mean_H, mean_I, mapped_cells (known cells), "
			"mapped_area (m^2), cells.")
		.def_property_readonly("last_update_ms", &GridSlam::last_update_ms,
							   "Wall time (ms) of the MRPT work in the last process() call.")
		.def_property_readonly("n_updates", &GridSlam::n_updates, "process() calls since the last reset.")
		.def_property_readonly("n_keyframes", &GridSlam::n_keyframes, "Scans inserted in the map since reset.")
		.def_property_readonly("last_inserted", &GridSlam::last_inserted,
							   "Whether the last process() call inserted its scan in the map.")
		.def_property_readonly("last_degenerate", &GridSlam::last_degenerate,
							   "Whether the last scan constrained some direction too weakly (min_constraint) "
							   "so that the odometry was kept along it.")
		.def(
			"trajectory",
			[](const GridSlam& s) {
				std::vector<std::array<double, 4>> t;
				{
					py::gil_scoped_release nogil;
					t = s.trajectory();
				}
				std::vector<double> flat;
				flat.reserve(4 * t.size());
				for (const auto& r : t) flat.insert(flat.end(), r.begin(), r.end());
				return to_numpy_2d<double>(std::move(flat), t.size(), 4);
			},
			"(N, 4) float64: stamp, x, y, yaw of the base for every scan since reset; the graph method's at "
			"its latest optimised keyframe poses, the others' as estimated when each scan came.")
		.def_property_readonly("n_loop_edges", &GridSlam::n_loop_edges,
							   "Loop-closure edges in the pose graph (graph method; 0 otherwise).")
		.def_property_readonly("method", &GridSlam::method);
}
