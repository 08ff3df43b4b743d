"""The batcher (``protores.service.batching``) on the shipped solver, without a server."""
from __future__ import annotations

import math

import numpy as np
import pytest

from protores.effectors import POSITION, ROTATION, Effector, EffectorBatch
from protores.errors import ProtoresError
from protores.service.batching import Batcher, SolveJob

pytestmark = pytest.mark.service

@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


def _job(solver, k, iterations=0):
    names = solver.skeleton.names
    effectors = [Effector(len(names) - 1, POSITION, position=[0.1 * k, 0.3, 0.2]),
                 Effector(0, ROTATION, rotation=[0, math.sin(0.1 * k), 0, math.cos(0.1 * k)])][: 1 + k % 2]
    return effectors, SolveJob(EffectorBatch.from_effectors([effectors]), iterations, sequence=k)


def test_batcher_gathers_concurrent_jobs_into_one_padded_pass(solver):
    batcher = Batcher(solver, max_batch=8, window_s=0.05)
    batcher._last_batch_size = 2  # as if concurrency had been seen: use the window
    jobs = [_job(solver, k) for k in range(8)]
    batcher.start()
    for _, job in jobs:
        batcher.submit(job)
    for _, job in jobs:
        assert job.done.wait(30) and job.error is None
    batcher.stop()
    assert batcher.passes == 1 and batcher.solved == 8
    for effectors, job in jobs:
        alone = solver.solve(EffectorBatch.from_effectors([effectors]))
        assert job.result.batch_size == 8
        np.testing.assert_allclose(job.result.global_positions, alone.global_positions[0].numpy(), atol=1e-4)


def test_batcher_with_max_batch_one_solves_one_at_a_time(solver):
    batcher = Batcher(solver, max_batch=1).start()
    jobs = [_job(solver, k)[1] for k in range(4)]
    for job in jobs:
        batcher.submit(job)
    for job in jobs:
        assert job.done.wait(30)
    batcher.stop()
    assert batcher.passes == 4 and all(job.result.batch_size == 1 for job in jobs)


def test_batcher_reports_solver_errors_and_keeps_working(solver):
    batcher = Batcher(solver, max_batch=4).start()
    bad = SolveJob(EffectorBatch.from_effectors([[Effector(999, POSITION, position=[0, 0, 0])]]), 0)
    batcher.solve_now(bad, timeout=30)
    assert isinstance(bad.error, ProtoresError)
    good = batcher.solve_now(_job(solver, 1)[1], timeout=30)
    batcher.stop()
    assert good.error is None and good.result is not None
