"""jaxplan's CPU code-generation setting (``_util.prefer_wide_vectors_on_cpu``):
``XLA_FLAGS`` gains ``--xla_cpu_prefer_vector_width=512`` on an AVX-512 host,
set on importing jaxplan before JAX's backend starts, and only there."""

import os


def _cpuinfo(tmp_path, flags):
    f = tmp_path / "cpuinfo"
    f.write_text(f"processor\t: 0\nvendor_id\t: AuthenticAMD\nflags\t\t: {flags}\n\nprocessor\t: 1\n")
    return str(f)


def test_wide_vectors_flag_is_set_only_where_it_applies(tmp_path, monkeypatch):
    """``_util.prefer_wide_vectors_on_cpu``: ``XLA_FLAGS`` gains the 512-bit
    preference on an AVX-512 host whose backend has not started, keeps the
    user's own flags, and is left alone where the user chose a width, where
    the CPU has no AVX-512, where ``XLA_FLAGS`` names a flags file, or once
    the backend is up."""
    from jax._src import xla_bridge

    from jaxplan._util import VECTOR_WIDTH_FLAG, prefer_wide_vectors_on_cpu

    wide = _cpuinfo(tmp_path, "fpu sse2 avx2 avx512f avx512dq")
    (tmp_path / "narrow").mkdir()
    narrow = _cpuinfo(tmp_path / "narrow", "fpu sse2 avx2 fma")
    monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda: False)

    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert prefer_wide_vectors_on_cpu(wide)
    assert os.environ["XLA_FLAGS"] == VECTOR_WIDTH_FLAG

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_thunk_runtime=true")
    assert prefer_wide_vectors_on_cpu(wide)
    assert os.environ["XLA_FLAGS"] == f"--xla_cpu_use_thunk_runtime=true {VECTOR_WIDTH_FLAG}"

    monkeypatch.setenv("XLA_FLAGS", "  ")
    assert prefer_wide_vectors_on_cpu(wide)
    assert os.environ["XLA_FLAGS"] == VECTOR_WIDTH_FLAG

    missing = str(tmp_path / "none")
    flags_file = str(tmp_path / "xla_flags.txt")  # XLA reads a value not starting with '-' as a file
    cases = (("--xla_cpu_prefer_vector_width=256", wide), ("", narrow), ("", missing), (flags_file, wide))
    for flags, info in cases:
        monkeypatch.setenv("XLA_FLAGS", flags)
        assert not prefer_wide_vectors_on_cpu(info)
        assert os.environ["XLA_FLAGS"] == flags

    monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda: True)
    monkeypatch.setenv("XLA_FLAGS", "")
    assert not prefer_wide_vectors_on_cpu(wide)
    assert os.environ["XLA_FLAGS"] == ""


def test_importing_jaxplan_sets_the_vector_width_before_the_backend_starts():
    """In a fresh process, ``import jaxplan`` runs before JAX's backend
    exists, so on this host ``XLA_FLAGS`` holds the 512-bit preference
    exactly when its CPU has AVX-512, and the backend that then starts is
    the one compiled with it (the flag was set while it was still absent)."""
    import subprocess
    import sys

    from jaxplan._util import VECTOR_WIDTH_FLAG

    code = (
        "import os\n"
        "from jax._src import xla_bridge\n"
        "import jaxplan\n"
        "up = xla_bridge.backends_are_initialized()\n"
        "import jax.numpy as jnp; jnp.ones(2).block_until_ready()\n"
        "print(up, os.environ.get('XLA_FLAGS', ''))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True, text=True, env=env)
    up, _, flags = out.stdout.strip().partition(" ")
    assert up == "False", "importing jaxplan started JAX's backend"
    assert (VECTOR_WIDTH_FLAG in flags) == _host_has_avx512(), flags


def _host_has_avx512() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            return "avx512f" in f.read().split()
    except OSError:
        return False


def _llvm_widths(tmp_path, flags: str) -> set:
    """The ``prefer-vector-width`` attributes of the LLVM IR that XLA emits
    for a small float64 loop, in a fresh process that imports jaxplan
    first and has ``XLA_FLAGS`` = ``flags`` plus a dump directory."""
    import re
    import subprocess
    import sys

    dump = tmp_path / f"dump{abs(hash(flags))}"
    code = (
        "import jaxplan, jax, jax.numpy as jnp\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "jax.jit(lambda x: jnp.sqrt(x) * x + 1.0)(jnp.linspace(1.0, 2.0, 4096)).block_until_ready()\n"
    )
    env = dict(os.environ, XLA_FLAGS=f"{flags} --xla_dump_to={dump}".strip())
    subprocess.run([sys.executable, "-c", code], capture_output=True, check=True, env=env)
    text = "".join(f.read_text() for f in dump.glob("*.ir-with-opt.ll"))
    assert text, "XLA wrote no LLVM IR"
    return set(re.findall(r'"prefer-vector-width"="(\d+)"', text))


def test_xla_emits_the_vector_width_that_jaxplan_sets(tmp_path):
    """What XLA's CPU compiler does with the flag: the LLVM IR of a fresh
    process that imports jaxplan prefers 512-bit vectors on an AVX-512
    host, and the width a user sets in ``XLA_FLAGS`` otherwise."""
    default = _llvm_widths(tmp_path, "")
    if _host_has_avx512():
        assert default == {"512"}
    else:  # jaxplan sets nothing: XLA's own default
        assert default <= {"256"}
    assert _llvm_widths(tmp_path, "--xla_cpu_prefer_vector_width=256") == {"256"}


def test_codegen_flags_key_what_xla_compiles_with():
    """``_util.codegen_flags``: equal for flag strings that compile alike
    (order, spacing, XLA's default width written out or not), different
    when a flag or the width differs."""
    from jaxplan._util import codegen_flags

    a = codegen_flags("--xla_cpu_use_thunk_runtime=true --xla_cpu_prefer_vector_width=512")
    assert a == codegen_flags(" --xla_cpu_prefer_vector_width=512   --xla_cpu_use_thunk_runtime=true")
    assert codegen_flags("") == codegen_flags("--xla_cpu_prefer_vector_width=256")
    assert a != codegen_flags("--xla_cpu_use_thunk_runtime=true")
    assert codegen_flags("") != codegen_flags("--xla_cpu_prefer_vector_width=512")


def test_explicit_xla_flags_write_out_only_the_default_width():
    """``_util.explicit_xla_flags``, the ``XLA_FLAGS`` a LocalCluster's
    workers get: XLA's default width written out where none is set, a set
    width and a flags file left as they are."""
    from jaxplan._util import explicit_xla_flags

    assert explicit_xla_flags("") == "--xla_cpu_prefer_vector_width=256"
    assert explicit_xla_flags("--xla_cpu_use_thunk_runtime=true") == (
        "--xla_cpu_use_thunk_runtime=true --xla_cpu_prefer_vector_width=256"
    )
    for kept in ("--xla_cpu_prefer_vector_width=512", "/etc/xla_flags.txt"):
        assert explicit_xla_flags(kept) == kept


def test_a_dask_worker_compiling_otherwise_refuses_its_chunk():
    """``executors._chunk_task`` raises ``ExecutorError`` (one line for the
    CLI) before planning anything when the driver's ``codegen_flags``
    differ from the worker's: its rows would differ in their last bits."""
    import pytest

    from jaxplan._util import codegen_flags
    from jaxplan.executors import ExecutorError, _chunk_task

    other = codegen_flags("--xla_cpu_prefer_vector_width=128")
    assert other != codegen_flags()
    with pytest.raises(ExecutorError, match="XLA_FLAGS"):
        _chunk_task("not: [a campaign", 0, [0], other)
