"""Same seed, same run; different seeds, different runs; in any process."""

import json
import subprocess
import sys

import numpy as np
import pytest

from epuck_swarm.cli.common import clean_json
from epuck_swarm.runspec import RunSpec
from epuck_swarm.trial import Trial

SPEC = RunSpec(size=16, density=0.2, swarm_density=0.5, steps=120, record_every=40)


def fingerprint(seed: int) -> dict:
    trial = Trial.build(SPEC, seed)
    r = trial.run()
    # NaN (no sample yet, e.g. the stuck share at t = 0) as None, so that equal runs compare
    # equal.
    return clean_json(
        {
            "series": r.series,
            "poses": trial.backend.poses().round(12).tolist(),
            "delivered": [r.delivered_P, r.delivered_NP],
            "motion": r.motion,
            "states": [c.state for c in trial.controllers],
        }
    )


@pytest.mark.slow
def test_same_seed_identical_and_other_seed_differs():
    a, b, c = fingerprint(4), fingerprint(4), fingerprint(5)
    assert a == b
    assert a["poses"] != c["poses"]


@pytest.mark.slow
def test_identical_in_another_process():
    code = (
        "import json; from tests.test_determinism import fingerprint; "
        "print(json.dumps(fingerprint(4)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="."
    )
    other = json.loads(out.stdout)
    here = json.loads(json.dumps(fingerprint(4)))
    assert other == here


def test_perceptions_identical_step_by_step():
    t1, t2 = Trial.build(SPEC, 9), Trial.build(SPEC, 9)
    for _ in range(30):
        p1, p2 = t1.backend.sense(), t2.backend.sense()
        assert p1 == p2
        a1 = [c.act(p) for c, p in zip(t1.controllers, p1, strict=True)]
        a2 = [c.act(p) for c, p in zip(t2.controllers, p2, strict=True)]
        assert a1 == a2
        t1.backend.step(a1)
        t2.backend.step(a2)
    assert np.array_equal(t1.backend.poses(), t2.backend.poses())
