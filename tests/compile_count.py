"""Counting XLA compilations in tests (jax.log_compiles records)."""

import contextlib
import logging

import jax


class _CompileCounter(logging.Handler):
    def __init__(self):
        super().__init__()
        self.names = []

    def emit(self, record):
        msg = record.getMessage()
        if msg.startswith("Compiling "):
            self.names.append(msg.split()[1])

    def count(self, fragment="simulate"):
        return sum(fragment in n for n in self.names)


@contextlib.contextmanager
def count_compiles():
    """Collect the names of the programs XLA compiles inside the block."""
    counter = _CompileCounter()
    logger = logging.getLogger("jax")
    logger.addHandler(counter)
    try:
        with jax.log_compiles(True):
            yield counter
    finally:
        logger.removeHandler(counter)
