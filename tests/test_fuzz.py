"""The fuzz suite (tests/fuzz_engine.py) on a fixed seed: every case exits 0 with a readable output, or
1 / 2 with one line, with no traceback, signal, hang, memory growth, terminal escape, modified input,
file touched outside the output folder, leaked secret or accepted attack; and every file written passes the
Khronos glTF validator with no error (none carried through from the input, none new). A long run: bench/fuzz.py."""
from __future__ import annotations

from conftest import data_folder, require_validator
from fuzz_engine import FAILURES, SEED_FILES, generate_cases, run_cases

CI_SEED = 20261217
CI_RANDOM_CASES = 300     # plus the fixed URI / link / argument families: about 40 s on 2 shared cores


def test_fuzz_fixed_seed():
    folder = data_folder(*SEED_FILES)
    require_validator()  # every output goes through it
    cases = generate_cases(CI_SEED, CI_RANDOM_CASES, folder)
    result = run_cases(cases, timeout=60.0)  # every exit-0 output validated
    counts = result["counts"]
    print(f"\nfuzz seed {CI_SEED}: {result['cases']} cases in {result['seconds']:.1f} s: "
          + ", ".join(f"{k} {v}" for k, v in counts.items() if v))
    shown = "\n".join(f"{name}: {problems}: {detail[-400:]}" for name, problems, detail in result["failures"][:10])
    assert not any(counts[f] for f in FAILURES), shown
    # The suite must exercise every outcome, or it tests nothing.
    assert counts["output"] > 20 and counts["refused"] > 100 and counts["usage"] > 5
    assert result["validated"] > 20  # the cases that wrote files (inspect's exit 0 writes none), every one
