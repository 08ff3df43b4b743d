"""Which requests leave the legs free (grounding's first question), against its definition."""
from __future__ import annotations

import torch

from protores.effectors import EffectorBatch
from protores.posing import _PYTHON_ROWS, _leaves_legs_free

LEGS = [11, 12, 13, 14, 15, 16, 17, 18]  # the CMU rig's thighs, shins, feet and toes
NUM_JOINTS = 19


def _by_definition(batch: EffectorBatch) -> torch.Tensor:
    """No effector of positive weight on any leg joint, one joint at a time."""
    on_legs = torch.zeros_like(batch.weights, dtype=torch.bool)
    for joint in LEGS:
        on_legs |= (batch.weights > 0) & (batch.joint_ids == joint)
    return ~on_legs.any(dim=1)


def test_free_legs_match_their_definition_on_random_batches():
    generator = torch.Generator().manual_seed(0)
    free_seen, sizes = 0, set()
    for _ in range(500):
        b, n = (int(v) for v in torch.randint(1, 17, (2,), generator=generator))
        sizes.add(b * n <= _PYTHON_ROWS)  # both the plain-Python and the numpy path
        joint_ids = torch.randint(0, NUM_JOINTS, (b, n), generator=generator)
        weights = torch.rand(b, n, generator=generator) * (torch.rand(b, n, generator=generator) > 0.3)
        batch = EffectorBatch(joint_ids, torch.zeros_like(joint_ids), torch.zeros(b, n, 6), torch.zeros(b, n), weights)
        expected = _by_definition(batch)
        got = torch.as_tensor(_leaves_legs_free(batch, LEGS, NUM_JOINTS))
        assert torch.equal(got, expected)
        free_seen += int(expected.sum())
    assert free_seen > 100 and sizes == {True, False}  # both answers occur, on both paths


def test_a_zero_weight_leg_effector_leaves_the_legs_free():
    batch = EffectorBatch(torch.tensor([[13, 7], [13, 7]]), torch.zeros(2, 2, dtype=torch.long), torch.zeros(2, 2, 6),
                          torch.zeros(2, 2), torch.tensor([[0.0, 1.0], [0.5, 1.0]]))
    assert torch.as_tensor(_leaves_legs_free(batch, LEGS, NUM_JOINTS)).tolist() == [True, False]
