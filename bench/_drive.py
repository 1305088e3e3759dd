"""Shared by the SLAM benches: a recorded drive of the reactive wanderer through a world."""
from offload_nav.core.paths import resolve
from offload_nav.core.scan import front_clearance
from offload_nav.nav.wander import wander_command
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world import load_world


def record_drive(world_file: str, n_scans: int, speed: float = 1.0) -> dict:
    """n_scans scans (720 beams, 10 Hz) of the wanderer at `speed` m/s: scans are (ranges, stamp, odometry
    pose, true pose) tuples; also the lidar's geometry, the laser mount, distance driven and collisions."""
    sim = JackalSim(load_world(resolve(world_file, "worlds")), SimConfig(beams=720, scan_rate=10.0))
    sim.command(speed, 0.0)
    scans = []
    while len(scans) < n_scans:
        res = sim.step()
        if res.scan is not None:
            o = sim.odometry
            scans.append((res.scan, res.scan_time, (o.x, o.y, o.yaw), sim.pose))
            sim.command(*wander_command(front_clearance(res.scan, sim.lidar.angles), speed=speed))
    lidar = sim.lidar
    drive = dict(scans=scans, angle_min=lidar.angle_min, angle_increment=lidar.angle_increment,
                 range_min=lidar.range_min, range_max=lidar.range_max, laser=sim.laser_offset,
                 distance=sim.distance_travelled, collisions=sim.collisions)
    sim.close()
    return drive
