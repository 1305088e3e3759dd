"""Tiny hand-written CARMEN logs for the unit tests (test_carmen.py, test_log2bag.py)."""


def flaser(ranges, laser, odom, stamp, kind="FLASER"):
    """An old-style laser line: n r_1..r_n laser pose, odometry pose, ipc stamp, host, logger stamp."""
    fields = [kind, str(len(ranges))] + [str(r) for r in ranges] + [str(v) for v in (*laser, *odom)]
    return " ".join(fields + [f"{stamp:.6f}", "nohost", f"{stamp:.6f}"])


def odom_line(pose, stamp):
    return " ".join(["ODOM"] + [str(v) for v in pose] + ["0.0", "0.0", "0.0", f"{stamp:.6f}", "nohost", "0.0"])


def robotlaser(start, fov, res, rmax, ranges, laser, robot, stamp):
    """A new-style ROBOTLASER1 line (laser_type 0, accuracy 0.01, remission_mode 0, no remissions)."""
    fields = ["ROBOTLASER1", "0", str(start), str(fov), str(res), str(rmax), "0.01", "0", str(len(ranges))]
    fields += [str(r) for r in ranges] + ["0"] + [str(v) for v in (*laser, *robot)]
    fields += ["0.0", "0.0", "0.5", "0.5", "0.0", f"{stamp:.6f}", "nohost", f"{stamp:.6f}"]
    return " ".join(fields)


def write_log(tmp_path, lines, name="log.clf"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


HEADER = ["# message_name [message contents] ipc_timestamp ipc_hostname logger_timestamp",
          "PARAM robot_front_laser_max 8.0 nohost 0"]
POSE = (1.0, 2.0, 0.5)
