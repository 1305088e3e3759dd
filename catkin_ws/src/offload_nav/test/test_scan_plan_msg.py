"""The offloading decision as one message (offload_nav/ScanPlan): every plan of an action set survives the
wire, and a plan with a range that is not positive is refused whole."""
import math

import pytest

rospy = pytest.importorskip("rospy")
from offload_nav.msg import ScanPlan as ScanPlanMsg  # noqa: E402
from offload_nav.offload.actions import ActionSet, ScanPlan, ScanRange  # noqa: E402
from offload_nav.ros.scan_plan import plan_msg, plan_of  # noqa: E402


@pytest.fixture(autouse=True)
def ros_time():
    saved = rospy.rostime.is_rostime_initialized()
    rospy.rostime.set_rostime_initialized(True)     # the throttled warning reads rospy's clock
    yield
    rospy.rostime.set_rostime_initialized(saved)


def wire(msg: ScanPlanMsg) -> ScanPlanMsg:
    from io import BytesIO
    buf = BytesIO()
    msg.serialize(buf)
    return ScanPlanMsg().deserialize(buf.getvalue())


@pytest.mark.parametrize("ranges", [(), (0.6, 1.2, 4.0, 12.0)])
def test_every_plan_of_an_action_set_survives_the_wire(ranges):
    actions = ActionSet(ranges)
    for a in [*range(actions.n), ScanRange(0.8), ScanRange(3.3)]:
        plan = actions.plan(a)
        got = plan_of(wire(plan_msg(plan, rospy.Time(0))), warn_period=5.0)
        assert got.offloading == plan.offloading and got.robot_range == pytest.approx(plan.robot_range)
        assert (got.cloud_range is None) if not plan.offloading else got.cloud_range == pytest.approx(plan.cloud_range)


def test_robot_only_plan_carries_no_cloud_range():
    msg = plan_msg(ScanPlan(robot_range=0.9), rospy.Time(0))
    assert (msg.offload, msg.cloud_range) == (False, 0.0)
    assert plan_of(msg, 5.0) == ScanPlan(robot_range=pytest.approx(0.9))


@pytest.mark.parametrize("robot, offload, cloud", [(0.0, False, 0.0), (-1.0, True, 12.0), (math.nan, False, 0.0),
                                                   (1.2, True, 0.0), (1.2, True, math.nan), (1.2, True, -3.0)])
def test_a_plan_with_a_bad_range_is_refused_whole(robot, offload, cloud):
    msg = ScanPlanMsg(robot_range=robot, offload=offload, cloud_range=cloud)
    assert plan_of(msg, 5.0) is None


def test_an_unclipped_cloud_range_is_accepted():
    assert plan_of(ScanPlanMsg(robot_range=1.2, offload=True, cloud_range=math.inf), 5.0).cloud_range == math.inf
