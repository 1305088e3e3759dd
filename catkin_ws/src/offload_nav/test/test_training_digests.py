"""The trainers' numerics, pinned: seeded short runs of every algorithm (straight and resumed, one env
and two, with corrections, the command line on the real env) give the stored digests of their weights,
optimizer state and episodes, and the shipped policies' weights are the stored ones
(test/support/training_digests.py computes them; its --shipped retrains the shipped policies)."""
import pytest
import torch

from support import training_digests as td

STORED = td.load()


@pytest.mark.parametrize("name", list(td.RUNS))
def test_a_seeded_short_run_gives_the_stored_digests(name):
    got = td.run_digests(name)
    assert got == td.expected(STORED, name), (
        f"{name}: the numerics changed (torch {torch.__version__}, stored with {STORED['torch']}); if that is "
        "intended, store the new digests with `python test/support/training_digests.py --write`")


def test_every_stored_run_is_computed():
    assert set(STORED["runs"]) == set(td.RUNS) - set(td.RESUMES_EXACTLY)


@pytest.mark.parametrize("model", td.SHIPPED)
def test_the_shipped_policies_weights_are_the_stored_ones(model):
    entry = STORED["shipped"][model]
    assert td.policy_file_digest(td.PKG / "models" / model) == entry["weights"]
    assert td.shipped_command(model) == entry["command"]
    # what the recorded command gives with this code (`training_digests.py --shipped DIR` retrains it)
    assert entry["retrained"] == entry["weights"], f"models/{model} is not what its command trains now"


def test_the_digest_sees_one_bit_of_one_weight():
    state = {"net": {"0.weight": torch.zeros(3, 2), "0.bias": torch.zeros(3)}, "steps": 4}
    flipped = {"net": {"0.weight": torch.zeros(3, 2), "0.bias": torch.zeros(3)}, "steps": 4}
    flipped["net"]["0.weight"].view(torch.int32)[1, 1] ^= 1   # the smallest positive float32
    assert td.state_digest(state) != td.state_digest(flipped)
    assert td.state_digest(state) != td.state_digest({**state, "steps": 5})
    assert td.state_digest(state) == td.state_digest({"steps": 4, "net": dict(reversed(state["net"].items()))})
