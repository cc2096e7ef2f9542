"""numba configuration done at `import firenav`: the cache folder and the vector width."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

_PROBE = (
    "import json, os, firenav, numba; "
    "print(json.dumps({'env': os.environ.get('NUMBA_CPU_FEATURES'), 'cfg': numba.config.CPU_FEATURES}))"
)


def _probe(**env: str) -> dict:
    full = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CPU_FEATURES", "FIRENAV_PREFER_512")}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", _PROBE], env=full, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _host_has_avx512() -> bool:
    import llvmlite.binding as ll

    return bool(ll.get_host_cpu_features().get("avx512f"))


def test_opt_out_and_user_setting_are_respected():
    assert _probe(FIRENAV_PREFER_512="0")["env"] is None
    assert _probe(NUMBA_CPU_FEATURES="+sse2")["env"] == "+sse2"


def test_512_bit_vectors_only_on_avx512_hosts():
    got = _probe()
    if _host_has_avx512():
        assert got["env"].endswith(",-prefer-256-bit") and got["cfg"] == got["env"]
        assert "+avx512f" in got["env"]
    else:
        assert got["env"] is None


@pytest.mark.parametrize("first", ["numba", "firenav"])
def test_setting_applies_whichever_is_imported_first(first):
    if not _host_has_avx512():
        pytest.skip("the host has no AVX-512: nothing is set")
    code = f"import {first}; " + _PROBE
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CPU_FEATURES", "FIRENAV_PREFER_512")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["cfg"] and got["cfg"].endswith(",-prefer-256-bit")
