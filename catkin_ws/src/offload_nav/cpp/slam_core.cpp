// offload_nav._slam_core: GridSlam: construction, the ICP / RBPF builders, scan processing and grid insertion.
#include "slam_core.hpp"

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

namespace
{
std::string read_text_file(const std::string& path)
{
	std::ifstream f(path);
	if (!f) throw std::invalid_argument("MRPT ini file not found or unreadable: '" + path + "'");
	std::stringstream ss;
	ss << f.rdbuf();
	return ss.str();
}
}  // namespace

GridSlam::GridSlam(SlamCoreOptions o) : opts_(std::move(o))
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

void GridSlam::reset()
{
	std::lock_guard<std::mutex> lk(mtx_);
	build();
}

bool GridSlam::process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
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

std::vector<std::array<double, 4>> GridSlam::trajectory() const
{
	std::lock_guard<std::mutex> lk(mtx_);
	if (graph_) return graph_->trajectory();
	return track_;
}

std::array<double, 3> GridSlam::pose() const
{
	std::lock_guard<std::mutex> lk(mtx_);
	return current_pose();
}

bool GridSlam::finish_update(bool inserted, std::chrono::steady_clock::time_point t0, double stamp)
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

std::array<double, 3> GridSlam::current_pose() const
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

void GridSlam::load_motion_model()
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

offload_nav::GraphSlamOptions GridSlam::graph_options() const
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

void GridSlam::patch_initializers(TSetOfMetricMapInitializers& inits) const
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

void GridSlam::build(const CPose2D* x0)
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

void GridSlam::insert_into_grid(COccupancyGridMap2D& g, const CObservation2DRangeScan& gscan, const CPose3D& pose,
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

const COccupancyGridMap2D& GridSlam::best_grid() const
{
	if (graph_) return graph_->grid();
	const CMultiMetricMap* mm =
		icp_ ? icp_->getCurrentlyBuiltMetricMap() : rbpf_->getCurrentlyBuiltMetricMap();
	auto g = mm ? mm->mapByClass<COccupancyGridMap2D>() : COccupancyGridMap2D::Ptr();
	if (!g) throw std::runtime_error("the SLAM map has no occupancy grid");
	return *g;
}
