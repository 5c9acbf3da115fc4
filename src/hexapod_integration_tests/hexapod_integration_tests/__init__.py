"""Cross-package and whole-graph tests of the hexapod stack; the tests live in ``test/``."""
