"""The first compile split over two processes (geardyn/kernels/warmup.py).

A fresh process with an empty kernel cache runs the three kinds of entry on the single
pair (the member loop with fixed and with adaptive steps, the block path). The tables
in warmup.py must name every callee with the argument types the entry gives it: then
numba compiles each callee once (twice would mean the table and the call site differ),
and the adaptive member loop's step comes from the helper through the cache (the fixed
step of a train this small is inlined into its loop, so it has no code of its own). The numbers must
be those of this process (its kernels compiled or loaded as usual). Two processes that
start together on one empty cache compile an entry once between them (the lock file).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import geardyn
from geardyn.analysis.simulate import initial_state
from geardyn.integrate import run_adaptive, run_fixed

SCRIPT = r"""
import json, numpy as np, geardyn
from geardyn.analysis.simulate import initial_state
from geardyn.integrate import kernel, run_adaptive, run_fixed
from geardyn.kernels import warmup
s = geardyn.load("single-pair"); cs = s.compile("reduced")
seen = {}
prepare = warmup.prepare
def watched(module, entry, args, cores):
    prepare(module, entry, args, cores)
    seen[entry] = [name for name, _, _ in warmup.callees(module, entry, args)]
warmup.prepare = watched
one = (cs.column[:, None], initial_state(s, "reduced")[:, None])
nine = (np.repeat(one[0], 9, axis=1), np.repeat(one[1], 9, axis=1))
states = {"fixed": run_fixed(cs, *one, 2, 64).state.tolist(),
          "blocks": run_fixed(cs, *nine, 2, 64).state.tolist(),
          "adaptive": run_adaptive(cs, *one, 2).state.tolist()}
module = kernel(cs)
compiled = {entry: {name: len(getattr(module, name).signatures) for name in names + [entry]}
            for entry, names in seen.items()}
step = module.rk_step_dopri5.stats
print(json.dumps(dict(states=states, compiled=compiled, step_hits=sum(step.cache_hits.values()),
                      step_misses=sum(step.cache_misses.values()),
                      fixed_step_signatures=len(module.rk_step_rk4.signatures))))
"""


def test_a_first_compile_compiles_every_callee_once_and_changes_no_number(tmp_path):
    env = dict(os.environ, GEARDYN_CACHE_DIR=str(tmp_path), GEARDYN_COMPILE_HELPER="1")
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result["compiled"]) == {"integrate_members_rk4", "integrate_blocks_rk4", "integrate_members_dopri5"}
    for entry, counts in result["compiled"].items():
        assert len(counts) >= 5, entry       # the entry and at least four callees
        assert set(counts.values()) == {1}, (entry, counts)
    if len(os.sched_getaffinity(0)) >= 2:
        # the helper compiled the adaptive loop's step into the cache; this process loaded it
        assert (result["step_hits"], result["step_misses"]) == (1, 0)
    # the single pair's fixed step is inlined into its member loop: never compiled on its own
    assert result["fixed_step_signatures"] == 0

    s = geardyn.load("single-pair")
    cs = s.compile("reduced")
    one = (cs.column[:, None], initial_state(s, "reduced")[:, None])
    nine = (np.repeat(one[0], 9, axis=1), np.repeat(one[1], 9, axis=1))
    expected = {"fixed": run_fixed(cs, *one, 2, 64).state, "blocks": run_fixed(cs, *nine, 2, 64).state,
                "adaptive": run_adaptive(cs, *one, 2).state}
    for path, state in expected.items():
        np.testing.assert_array_equal(np.array(result["states"][path]), state, err_msg=path)


TWIN = r"""
import json, numpy as np, geardyn
from geardyn.analysis.simulate import initial_state
from geardyn.integrate import kernel, run_fixed
s = geardyn.load("single-pair"); cs = s.compile("reduced")
state = run_fixed(cs, cs.column[:, None], initial_state(s, "reduced")[:, None], 2, 64).state
stats = kernel(cs).integrate_members_rk4.stats
print(json.dumps(dict(state=state.tolist(), hits=sum(stats.cache_hits.values()),
                      misses=sum(stats.cache_misses.values()))))
"""


def test_two_processes_compile_an_entry_once(tmp_path):
    """Two processes needing the same entry of a new gear train at once: one compiles it,
    the other waits on the lock file and loads it from the cache; the same numbers."""
    env = dict(os.environ, GEARDYN_CACHE_DIR=str(tmp_path))
    twins = [subprocess.Popen([sys.executable, "-c", TWIN], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = []
    for twin in twins:
        out, err = twin.communicate(timeout=1200)
        assert twin.returncode == 0, err[-2000:]
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert sorted((r["hits"], r["misses"]) for r in results) == [(0, 1), (1, 0)]
    np.testing.assert_array_equal(np.array(results[0]["state"]), np.array(results[1]["state"]))
