"""Bit-for-bit replay: the estimators' beliefs on fixed seeds equal the recorded ones.

Recorded at commit b2e49cf (the numpy estimators, before the numba kernels) on x86_64 with
numpy 2.4.6 in /work/venv; bit-exact hashes depend on the platform and library versions.
Regenerate with ``python tests/replay.py`` only for an intended change of
behaviour.
"""

import pytest
from replay import replay_hashes

#: sha256 of the raw observations (the same match for every wrapper)
OBS = "77b4fec7947543e97d70524cebe9ed6cc7ab89674225fd8f7161de366d3c2c4c"
#: sha256 of the Belief contents per wrapper
BELIEFS = {
    "ekf": "ae5282624d5f925160fac69cb3ac228a6dcc77584765bebe124c254e888e6a0c",
    "mean": "38119ff9a0698c9f4fc9b0383ba60dedae238d2e2056ea58c31aced31ef6079d",
    "fused": "aad154f691c075acdc3870e4dde351d54c3711b5aee59e08fe893ae6df4a7597",
}


@pytest.mark.parametrize("name", sorted(BELIEFS))
def test_beliefs_replay_bit_for_bit(name):
    obs, beliefs = replay_hashes(name)
    assert obs == OBS
    assert beliefs == BELIEFS[name]
