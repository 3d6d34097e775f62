"""Bit-for-bit replay: the estimators' beliefs on fixed seeds equal the recorded ones.

Recorded at commit b2e49cf (the numpy estimators, before the numba kernels) on x86_64 with
numpy 2.4.6 / OpenBLAS 0.3.31 in /work/venv; bit-exact hashes depend on the platform and
library versions. The kernels reproduce numpy's order of operations, including OpenBLAS's
fused multiply-adds in matrix products, so the beliefs are identical, not merely close.
Regenerate (``python tests/replay.py``) only for an intended change of behaviour.
"""

import pytest
from replay import variant_hashes

#: sha256 of the raw observations (the same match for every wrapper of a variant)
OBS = "77b4fec7947543e97d70524cebe9ed6cc7ab89674225fd8f7161de366d3c2c4c"
#: variant -> (raw observations, Belief contents)
RECORDED = {
    "ekf": (OBS, "ae5282624d5f925160fac69cb3ac228a6dcc77584765bebe124c254e888e6a0c"),
    # re-recorded on main at 3badd6a (numpy code), where the mean baseline's unknown ball
    # velocity became an infinite variance
    "mean": (OBS, "960063f63ebcee23815892057fbd2b1c0e67ede88ec099324e9df150cc9ca428"),
    # re-recorded on branch trust: the common-shift evidence changes the trust values
    "fused": (OBS, "b7bb1a4df1494b7ecc06940aa82aadb79cfdb92ed82bf0b1bc06b8264c30ea09"),
    # landmarks seen by type only, and a kidnapped robot that re-localises (6 times in all)
    "ekf_type_landmarks_kidnap": ("b0ce17dc601f2e5c0ff280c39fd61d21af29afd6b95f87871f59c2be4a0ba6ef",
                                  "516f2f385d2a693ac2cdb09ac8d1e58fbace218bbf32594de0090ba5a91a8e6f"),
}


@pytest.mark.parametrize("variant", sorted(RECORDED))
def test_beliefs_replay_bit_for_bit(variant):
    assert variant_hashes(variant) == RECORDED[variant]
