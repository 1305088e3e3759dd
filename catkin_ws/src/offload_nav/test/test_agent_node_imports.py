"""The offload agent node runs a baseline policy without loading torch: its start (and its respawn after
a crash) takes 0.6 s instead of 2.5 s idle, and instead of 17 s on a loaded core, where the robot goes
on without offloading decisions. A learned policy still loads torch when it is made."""
import subprocess
import sys

import pytest

CHECK = """
import sys
import offload_nav.nodes.offload_agent_node
from offload_nav.offload.baselines import BASELINES, make_policy
for name in BASELINES:
    make_policy(name)
print('torch' in sys.modules)
make_policy('offload_ddqn.pt')
print('torch' in sys.modules)
"""


def test_a_baseline_agent_does_not_load_torch_and_a_learned_one_does():
    pytest.importorskip("rospy")
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"], out.stdout


def test_the_agents_exports_load_on_first_use():
    import offload_nav.agents as agents
    from offload_nav.agents.errors import PolicyFileError
    from offload_nav.agents.policy_io import PolicyFileError as from_policy_io
    assert agents.PolicyFileError is PolicyFileError is from_policy_io
    assert set(agents.__all__) <= set(dir(agents))
    for name in agents.__all__:
        assert getattr(agents, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        agents.nonexistent
