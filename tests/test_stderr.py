"""The CLI's stderr filter drops exactly XLA's two known-spurious warm-start
lines (jaxplan/_stderr.py) and passes everything else through unchanged."""

import subprocess
import sys

from jaxplan._stderr import filter_chunks, is_spurious

AOT = (
    b"E1215 13:42:08.123537   20607 cpu_aot_loader.cc:220] Loading XLA:CPU AOT result. Target machine "
    b"feature +prefer-no-gather is not  supported on the host machine. Machine type used for XLA:CPU "
    b"compilation doesn't match the machine type for execution. Compile machine features: [+64bit,+adx] "
    b"vs host machine features: [adx]. This could lead to execution errors such as SIGILL.\n"
)
AOT_SCATTER = AOT.replace(b"prefer-no-gather", b"prefer-no-scatter")
PJRT = (
    b"W1215 13:42:08.122955   20593 pjrt_executable.cc:642] Assume version compatibility. "
    b"PjRt-IFRT does not track XLA executable versions.\n"
)
# A genuine error from the same loader (a real missing feature) must reach the user.
REAL_AOT = AOT.replace(b"+prefer-no-gather", b"+avx512fp16")
REAL = b"E1215 13:42:09.000001   20607 cpu_compiler.cc:99] Something genuinely failed.\n"


def _run(chunks):
    return b"".join(filter_chunks(chunks))


def test_only_the_two_known_lines_are_dropped():
    assert is_spurious(AOT) and is_spurious(AOT_SCATTER) and is_spurious(PJRT)
    assert not is_spurious(REAL_AOT) and not is_spurious(REAL)
    mine = b"jaxplan: error: campaign key 'batch' = -1: must be >= 1\n"
    stream = [PJRT, AOT, b"chunk 1/3 ...\n", AOT_SCATTER, REAL, REAL_AOT, mine]
    assert _run(stream) == b"chunk 1/3 ...\n" + REAL + REAL_AOT + mine


def test_lines_split_across_reads_and_live_progress():
    data = PJRT + AOT + b"\r[####      ] 4/10" + b"\r[########  ] 8/10\n" + REAL
    pieces = [data[i : i + 7] for i in range(0, len(data), 7)]
    assert _run(pieces) == b"\r[####      ] 4/10\r[########  ] 8/10\n" + REAL
    # A progress update with no line end yet is forwarded at once, not held.
    first = next(iter(filter_chunks([b"\r[##   ] 2/10"])))
    assert first == b"\r[##   ] 2/10"
    # An unterminated last line that is not spurious still comes out.
    assert _run([b"E1215 partial error without newline"]) == b"E1215 partial error without newline"


def test_cli_stderr_still_carries_user_errors():
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "sweep", "no-such-campaign.yaml"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("jaxplan: error:"), p.stderr
