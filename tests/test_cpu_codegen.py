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
    the CPU has no AVX-512, or once the backend is up."""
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

    missing = str(tmp_path / "none")
    for flags, info in (("--xla_cpu_prefer_vector_width=256", wide), ("", narrow), ("", missing)):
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

    from jaxplan._util import VECTOR_WIDTH_FLAG, _has_avx512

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
    assert (VECTOR_WIDTH_FLAG in flags) == _has_avx512(), flags
